"""Stage 7, studies: verification against Newmark, parameter families, worked examples and
the reproduction report of the seed paper.

Imports: any stage below.
"""
