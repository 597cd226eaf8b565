"""Generated numpy modules of the qvsym presets (written by qvsym.codegen; do not edit).

Installed as the package qvsym.generated. Regenerate with `qvsym generate --all`;
`qvsym generate --check` proves the files match the generator."""
