"""Machine code for the closed form: the generated harmonic functions compiled through LLVM.

A generated harmonic module (:mod:`qvsym.codegen.writer`) is straight-line arithmetic on
floats: unpack Q and p, a few thousand common subexpressions, stores into R, dR/dQ, dR/dw,
dR/dp and the velocity Jacobian. This module reads that source with :mod:`ast` (it is the
committed, sealed text, so nothing is regenerated), translates each function to LLVM IR
(written as text by :mod:`qvsym.hb.point_ir`, the batch loop with ``llvmlite.ir``) and compiles
it with llvmlite (the code generator numba is built on) to machine code in a fraction of a
second. Compiling the same text with numba would take 10-20 s per module (its
type inference is the bottleneck on code this long).

Only the function a caller asks for is parsed and compiled, on its first call; ``residual``
and ``jacobian`` use an already compiled ``residual_jacobian`` and otherwise compile their own
(shorter) generated function, which evaluates the same expressions of the module's joint CSE
(the same numbers, bit for bit). No LLVM IR optimization runs: the IR is already straight-line
SSA after the generator's CSE, and measured per call the O2 pipeline gained nothing while it
took 60-80 % of the compile time. The code generator runs at level 1 (better register
allocation, about 1.3x faster calls) for functions up to :data:`FAST_CODEGEN_STATEMENTS`
statements and at level 0 above, where level 1 costs 4-5x the compile time.

Each function ``name`` becomes two entry points with C signatures:

- ``name(double *Q, double w, double *p, double *out0, double *out1, double *out2)``, one
  point; outputs are C-ordered arrays (N,), (N, N), (N, P) written in full (zeros included);
- ``name_batch(double *Q, double *w, double *p, double *out0, ..., int64 B)``, B points in
  the (N, B), (B,), (P, B) layout of the numpy functions, outputs (N, B), (N, N, B), ...

The arithmetic is the generated text evaluated in its own order, without reassociation or
fast-math, so results equal the numpy functions' to the last bit or within an ulp (integer
powers go through ``llvm.pow``). :func:`compiled_module` returns None (and the numpy module is
used) when llvmlite is missing, ``QVSYM_NO_NUMBA`` is set, or the text holds a construct the
translator does not know; the reason is logged at debug level. The compiled object code is
cached per text and CPU in the qvsym cache (``hb/``), so later processes load it.
"""

from __future__ import annotations

import ast
import ctypes
import hashlib
import logging
import os
import threading
from pathlib import Path

import numpy as np

from qvsym.hb.point_ir import Unsupported, point_function_ir

__all__ = ["compiled_module", "CompiledHarmonic", "available", "FUNCTIONS", "FAST_CODEGEN_STATEMENTS"]

log = logging.getLogger(__name__)

#: the generated functions with a compiled equivalent
FUNCTIONS = ("residual", "jacobian", "residual_jacobian", "jacobian_params", "velocity_jacobian")

#: functions with at most this many statements get LLVM's codegen level 1, longer ones level 0
#: (measured on quarter-vehicle: H = 7 residual_jacobian, 1189 statements, 0.36 s to compile at
#: level 1 and 2.7 us a call against 0.15 s and 3.8 us at level 0; v = 2, H = 14 jacobian,
#: 2603 statements, 1.4 s against 0.27 s, 6.7 us against 8.3 us a call)
FAST_CODEGEN_STATEMENTS = 1500

_LOCK = threading.Lock()
_MODULES = {}          # (file, seal) -> CompiledHarmonic or None
_ENGINE = None         # one MCJIT engine for the process
_LLVM = None           # (llvmlite.binding, {codegen level: target machine})
_CALLERS = None        # (point, batch, numba?) callers of compiled addresses


def available():
    """(True, "") if llvmlite can compile here, else (False, why)."""
    if os.environ.get("QVSYM_NO_NUMBA") or os.environ.get("QVSYM_NO_JIT"):
        return False, "QVSYM_NO_NUMBA is set"
    try:
        _llvm()
    except Exception as exc:  # fallback: ImportError or a broken LLVM; the reason is returned to the caller
        return False, f"llvmlite is not usable ({type(exc).__name__}: {exc})"
    return True, ""


def _llvm():
    global _LLVM, _ENGINE
    if _LLVM is None:
        import llvmlite.binding as llvm

        llvm.initialize_native_target()
        llvm.initialize_native_asmprinter()
        target = llvm.Target.from_default_triple()
        cpu, features = llvm.get_host_cpu_name(), llvm.get_host_cpu_features().flatten()
        # level 0: fast instruction selection and register allocation; level 1: the greedy
        # allocator (faster code, superlinear compile time on long functions)
        machines = {level: target.create_target_machine(cpu=cpu, features=features, opt=level) for level in (0, 1)}
        backing = llvm.parse_assembly("")
        _ENGINE = llvm.create_mcjit_compiler(backing, machines[0])
        _LLVM = (llvm, machines)
    return _LLVM


# ----------------------------------------------------------------------------- translation

class _Function:
    """One generated function parsed into its parts (inputs, statements, outputs)."""

    def __init__(self, fn, n_unknowns, n_params):
        self.name = fn.name
        self.inputs = {}      # name -> ("Q", i) | ("p", i) | ("w", 0)
        self.arrays = {}      # array name -> (shape, fill)
        self.outputs = []     # array names in return order
        self.body = []        # ("let", name, expr) | ("store", array, flat index, expr)
        self.inputs["w"] = ("w", 0)
        self.n_unknowns, self.n_params = int(n_unknowns), int(n_params)
        for st in fn.body:
            if isinstance(st, ast.Expr) and isinstance(st.value, ast.Constant):
                continue  # docstring
            if isinstance(st, ast.Return):
                vals = st.value.elts if isinstance(st.value, ast.Tuple) else [st.value]
                self.outputs = [v.id for v in vals]
                continue
            if not isinstance(st, ast.Assign) or len(st.targets) != 1:
                raise Unsupported(f"statement {ast.dump(st)[:60]}")
            target, value = st.targets[0], st.value
            if isinstance(target, ast.Tuple):
                if isinstance(value, ast.Call):
                    continue  # _Q, w, _p, _shape = _inputs(Q, w, p)
                src = value.id if isinstance(value, ast.Name) else None
                kind = {"_Q": "Q", "_p": "p"}.get(src)
                if kind is None:
                    raise Unsupported(f"unpacking of {src}")
                for i, elt in enumerate(target.elts):
                    self.inputs[elt.id] = (kind, i)
                continue
            if isinstance(target, ast.Name) and isinstance(value, ast.Call) and _is_allocation(value):
                self.arrays[target.id] = (_shape_of(value), value.func.attr)
                continue
            if isinstance(target, ast.Name):
                self.body.append(("let", target.id, value))
                continue
            if isinstance(target, ast.Subscript) and isinstance(target.value, ast.Name):
                arr = target.value.id
                shape = self.arrays[arr][0]
                idx = target.slice
                idx = [e.value for e in idx.elts] if isinstance(idx, ast.Tuple) else [idx.value]
                flat = 0
                for k, s in zip(idx, shape):
                    flat = flat * s + int(k)
                self.body.append(("store", arr, flat, value))
                continue
            raise Unsupported(f"assignment to {ast.dump(target)[:60]}")
        if not self.outputs:
            raise Unsupported("no return")
        if len(self.outputs) > 3:
            raise Unsupported("more than three outputs")


def _is_allocation(call):
    f = call.func
    return isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "numpy" and \
        f.attr in ("empty", "zeros")


def _shape_of(call):
    arg = call.args[0]
    if isinstance(arg, ast.BinOp):  # (N, N) + _shape
        arg = arg.left
    if not isinstance(arg, ast.Tuple):
        raise Unsupported("array shape")
    return tuple(int(e.value) for e in arg.elts)


class _Emitter:
    """LLVM IR of the batch wrapper of one parsed function (the point function itself is
    written as text by :func:`qvsym.hb.point_ir.point_function_ir`)."""

    def __init__(self, module, parsed):
        from llvmlite import ir

        self.ir = ir
        self.dbl = ir.DoubleType()
        self.i64 = ir.IntType(64)
        self.module = module
        self.parsed = parsed

    def declare_point(self, name):
        """Declaration of void name(double *Q, double w, double *p, double *out0, double *out1, double *out2)."""
        ir, dbl = self.ir, self.dbl
        dptr = dbl.as_pointer()
        return ir.Function(self.module, ir.FunctionType(ir.VoidType(), [dptr, dbl, dptr, dptr, dptr, dptr]), name=name)

    def build_batch(self, name, point):
        """void name(double *Q, double *w, double *p, double *out0, ..., int64 B): a loop over
        the B points calling ``point`` on gathered copies (Q (N, B), p (P, B), outputs (..., B))."""
        ir, dbl, i64 = self.ir, self.dbl, self.i64
        dptr = dbl.as_pointer()
        fn = ir.Function(self.module, ir.FunctionType(ir.VoidType(), [dptr, dptr, dptr, dptr, dptr, dptr, i64]),
                         name=name)
        Q, w, p, o0, o1, o2, B = fn.args
        b = ir.IRBuilder(fn.append_basic_block("entry"))
        N = len([1 for k, _ in self.parsed.inputs.values() if k == "Q"]) or 1
        P = len([1 for k, _ in self.parsed.inputs.values() if k == "p"]) or 1
        N = max(N, self.parsed.n_unknowns)
        P = max(P, self.parsed.n_params)
        sizes = [int(np.prod(self.parsed.arrays[a][0])) for a in self.parsed.outputs]
        sizes += [1] * (3 - len(sizes))
        q = b.alloca(dbl, size=N)
        pp = b.alloca(dbl, size=P)
        tmp = [b.alloca(dbl, size=s) for s in sizes]
        outs = [o0, o1, o2]

        def counted(builder, count, body):
            """for i in range(count): body(builder, i)"""
            head = builder.block
            loop = fn.append_basic_block()
            after = fn.append_basic_block()
            builder.cbranch(builder.icmp_signed(">", count, ir.Constant(i64, 0)), loop, after)
            builder.position_at_end(loop)
            i = builder.phi(i64)
            i.add_incoming(ir.Constant(i64, 0), head)
            body(builder, i)
            nxt = builder.add(i, ir.Constant(i64, 1))
            i.add_incoming(nxt, builder.block)
            builder.cbranch(builder.icmp_signed("<", nxt, count), loop, after)
            builder.position_at_end(after)

        def lane_body(bb, lane):
            def gather(src, dst):
                return lambda b2, i: b2.store(b2.load(b2.gep(src, [b2.add(b2.mul(i, B), lane)])), b2.gep(dst, [i]))

            counted(bb, ir.Constant(i64, N), gather(Q, q))
            counted(bb, ir.Constant(i64, P), gather(p, pp))
            wl = bb.load(bb.gep(w, [lane]))
            bb.call(point, [q, wl, pp] + tmp)
            for k, arr in enumerate(self.parsed.outputs):
                def scatter(b2, i, src=tmp[k], dst=outs[k]):
                    b2.store(b2.load(b2.gep(src, [i])), b2.gep(dst, [b2.add(b2.mul(i, B), lane)]))

                counted(bb, ir.Constant(i64, sizes[k]), scatter)

        counted(b, B, lane_body)
        b.ret_void()
        return fn


# ----------------------------------------------------------------------------- the compiled module

#: bumped whenever the translation changes (part of the key of cached object code)
TRANSLATOR_VERSION = 3

#: outputs of each compiled function, as shapes in terms of N (unknowns) and P (parameters)
_OUTPUTS = {"residual": (("N",),), "jacobian": (("N", "N"), ("N",)),
            "residual_jacobian": (("N",), ("N", "N"), ("N",)), "jacobian_params": (("N", "P"),),
            "velocity_jacobian": (("N", "N"),)}
#: compiled functions that serve a function: name -> ((compiled function, outputs kept), ...);
#: the first one already compiled in this process is used, else the last (the function's own)
#: is compiled (the same expressions either way, see the module docstring)
_SERVED = {"residual": (("residual_jacobian", (0,)), ("residual", (0,))),
           "jacobian": (("residual_jacobian", (1, 2)), ("jacobian", (0, 1))),
           "residual_jacobian": (("residual_jacobian", (0, 1, 2)),),
           "jacobian_params": (("jacobian_params", (0,)),), "velocity_jacobian": (("velocity_jacobian", (0,)),)}


class CompiledHarmonic:
    """Compiled entry points of one generated harmonic module, with the numpy functions'
    interface: ``residual(Q, w, p)``, ``jacobian``, ``residual_jacobian``, ``jacobian_params``,
    ``velocity_jacobian``, shapes (N, *B) as in the generated module. ``residual`` and
    ``jacobian`` run an already compiled ``residual_jacobian``, else their own function.

    Attributes
    ----------
    module : module
        The generated module it was compiled from.
    N, P : int
        Unknowns and parameters.
    compile_seconds : float
        Time spent compiling (or loading cached object code) in this process.
    compiled_functions : dict
        name -> {"statements", "codegen_level", "seconds", "cached"} of each function compiled
        or loaded in this process ("statements" and "codegen_level" are None when loaded).
    """

    def __init__(self, module):
        self.module = module
        self.N = int(module.N_UNKNOWNS)
        self.P = len(module.PARAMETERS)
        self._text = Path(module.__file__).read_text(encoding="utf-8")
        self._seal = hashlib.sha256(self._text.encode()).hexdigest()[:16]
        self._addr = {}
        self._cfunc = {}
        self._shapes = {}
        self._broken = {}
        self._routes = {}
        self.compile_seconds = 0.0
        self.compiled_functions = {}

    def __repr__(self):
        return f"CompiledHarmonic({self.module.MODEL!r}, H={self.module.HARMONICS}, v={self.module.SUBHARMONIC})"

    # -- compilation
    def parsed(self, name):
        """The generated function ``name`` parsed for translation (only its own text: parsing
        a whole module of 400 kB costs about 0.4 s)."""
        start = self._text.find(f"\ndef {name}(")
        if start >= 0:
            stop = self._text.find("\ndef ", start + 1)
            nodes = ast.parse(self._text[start + 1:stop if stop >= 0 else len(self._text)]).body
        else:
            nodes = ast.parse(self._text).body
        found = [node for node in nodes if isinstance(node, ast.FunctionDef) and node.name == name]
        if not found:
            raise Unsupported(f"the module has no function {name}")
        return _Function(found[0], self.N, self.P)

    def shapes(self, name):
        """Output shapes of compiled function ``name`` (without the batch)."""
        dims = {"N": self.N, "P": self.P}
        return [tuple(dims[d] for d in s) for s in _OUTPUTS[name]]

    def address(self, name, batch=False):
        """Machine-code address of compiled function ``name`` (or its batch loop), compiling
        or loading it on first use. C signatures in the module docstring."""
        key = (name, bool(batch))
        if key not in self._addr:
            self._compile(name)
        return self._addr[key]

    def route(self, name):
        """(compiled function, outputs kept) that serves the generated function ``name``: one
        already compiled in this process, else ``name``'s own, compiled now."""
        r = self._routes.get(name)
        if r is None:
            options = _SERVED[name]
            r = next((o for o in options if (o[0], False) in self._addr), options[-1])
            self.address(r[0])
            self._routes[name] = r
        return r

    def cache_key(self, name):
        """Key of the cached object code of compiled function ``name`` (with the CPU, see
        ``_object_path``)."""
        return "\n".join([str(TRANSLATOR_VERSION), str(FAST_CODEGEN_STATEMENTS), self._seal, name])

    def _compile(self, name):
        import time

        llvm, machines = _llvm()
        t0 = time.perf_counter()
        symbol = f"qvsym_{self._seal}_{name}"
        info = {"statements": None, "codegen_level": None, "cached": True}
        with _LOCK:
            if _ENGINE.get_function_address(symbol) == 0:
                key = self.cache_key(name)
                obj = _cached_object(key, llvm)
                if obj is None:
                    obj, info = self._object(name, symbol, machines)
                    _store_object(key, llvm, obj)
                _ENGINE.add_object_file(llvm.ObjectFileRef.from_data(obj))
                _ENGINE.finalize_object()
            self._addr[(name, False)] = _ENGINE.get_function_address(symbol)
            self._addr[(name, True)] = _ENGINE.get_function_address(symbol + "_batch")
        if not self._addr[(name, False)] or not self._addr[(name, True)]:
            raise Unsupported(f"{name}: symbol not found after compilation")
        seconds = time.perf_counter() - t0
        self.compile_seconds += seconds
        self.compiled_functions[name] = dict(info, seconds=seconds)

    def _object(self, name, symbol, machines):
        """Object code of ``name`` and {"statements", "codegen_level", "cached": False}."""
        import llvmlite.binding as llvm
        from llvmlite import ir

        parsed = self.parsed(name)
        if [self.shapes(name)] != [[parsed.arrays[a][0] for a in parsed.outputs]]:
            raise Unsupported(f"{name}: unexpected outputs")
        level = 1 if len(parsed.body) <= FAST_CODEGEN_STATEMENTS else 0
        tm = machines[level]
        ref = llvm.parse_assembly(point_function_ir(parsed, symbol, tm.triple))
        mod = ir.Module(name=symbol + "_batch")
        mod.triple = tm.triple
        em = _Emitter(mod, parsed)
        em.build_batch(symbol + "_batch", em.declare_point(symbol))
        ref.link_in(llvm.parse_assembly(str(mod)))
        ref.verify()
        return tm.emit_object(ref), {"statements": len(parsed.body), "codegen_level": level, "cached": False}

    def usable(self, name):
        """True when ``name`` runs compiled (compiling what serves it now if needed); False,
        once and for all, when its text cannot be compiled (the reason is logged at debug level)."""
        if name in self._routes:
            return True
        if name in self._broken:
            return False
        try:
            self.route(name)
            return True
        except (Unsupported, SyntaxError, OSError, KeyError,  # fallback: numpy path, the reason in _broken and the log
                ValueError, RuntimeError) as exc:
            self._broken[name] = str(exc)
            log.debug("qvsym: %s of %s runs in numpy (%s)", name, self.module.MODEL, exc)
            return False

    def prepare(self, names=("residual_jacobian",)):
        """Compile ``names`` now (raises :class:`Unsupported` when the text cannot be compiled)."""
        for n in names:
            self.route(n)
        return self

    # -- calls from Python
    def _callers(self):
        """(point, batch) callers of a compiled address: numba trampolines (about a
        microsecond a call) or, without numba, ctypes."""
        global _CALLERS
        if _CALLERS is None:
            try:
                from qvsym.hb.kernel import closed_form_batch, closed_form_point

                _CALLERS = (closed_form_point, closed_form_batch, True)
            except Exception:  # fallback: numba missing or broken: ctypes (slower per call, same result)
                _CALLERS = (None, None, False)
        return _CALLERS

    def _ctypes_function(self, name, batch):
        key = (name, batch)
        f = self._cfunc.get(key)
        if f is None:
            c = ctypes
            if batch:
                proto = c.CFUNCTYPE(None, c.c_void_p, c.c_void_p, c.c_void_p, c.c_void_p, c.c_void_p, c.c_void_p,
                                    c.c_int64)
            else:
                proto = c.CFUNCTYPE(None, c.c_void_p, c.c_double, c.c_void_p, c.c_void_p, c.c_void_p, c.c_void_p)
            f = self._cfunc[key] = proto(self.address(name, batch))
        return f

    def call(self, name, Q, w, p):
        """Evaluate the generated function ``name`` (shapes as the numpy function's)."""
        target, keep = self._routes.get(name) or self.route(name)
        Q = np.asarray(Q, dtype=float)
        w = np.asarray(w, dtype=float)
        p = np.asarray(p, dtype=float)
        if Q.ndim == 0 or Q.shape[0] != self.N:
            raise ValueError(f"Q must have shape ({self.N}, *batch), got {Q.shape}")
        if p.ndim == 0 or p.shape[0] != self.P:
            raise ValueError(f"p must have shape ({self.P}, *batch) in the order {self.module.PARAMETERS}, "
                             f"got {p.shape}")
        shapes = self._shapes.get(target)
        if shapes is None:
            shapes = self._shapes[target] = self.shapes(target)
        point, batch, fast = self._callers()
        if Q.ndim == 1 and w.ndim == 0 and p.ndim == 1:
            Q = np.ascontiguousarray(Q)
            p = np.ascontiguousarray(p)
            outs = [np.empty(s) for s in shapes]
            pad = outs + [outs[0]] * (3 - len(outs))
            if fast:
                point(self.address(target), Q, float(w), p, *pad)
            else:
                self._ctypes_function(target, False)(Q.ctypes.data, float(w), p.ctypes.data,
                                                     *[o.ctypes.data for o in pad])
        else:
            shape = np.broadcast_shapes(Q.shape[1:], w.shape, p.shape[1:])
            B = int(np.prod(shape))
            Q = Q.reshape(Q.shape + (1,) * (len(shape) + 1 - Q.ndim))
            p = p.reshape(p.shape + (1,) * (len(shape) + 1 - p.ndim))
            Qc = np.ascontiguousarray(np.broadcast_to(Q, (self.N,) + shape).reshape(self.N, B))
            wc = np.ascontiguousarray(np.broadcast_to(w, shape).reshape(B))
            pc = np.ascontiguousarray(np.broadcast_to(p, (self.P,) + shape).reshape(self.P, B))
            outs = [np.empty(s + (B,)) for s in shapes]
            pad = outs + [outs[0]] * (3 - len(outs))
            if B and fast:
                batch(self.address(target, True), Qc, wc, pc, *pad, B)
            elif B:
                self._ctypes_function(target, True)(Qc.ctypes.data, wc.ctypes.data, pc.ctypes.data,
                                                    *[o.ctypes.data for o in pad], B)
            outs = [o.reshape(s + shape) for o, s in zip(outs, shapes)]
        outs = [outs[k] for k in keep]
        return outs[0] if len(outs) == 1 else tuple(outs)

    def residual(self, Q, w, p):
        """R, shape (N, *B)."""
        return self.call("residual", Q, w, p)

    def jacobian(self, Q, w, p):
        """(dR/dQ (N, N, *B), dR/dw (N, *B))."""
        return self.call("jacobian", Q, w, p)

    def residual_jacobian(self, Q, w, p):
        """(R, dR/dQ, dR/dw)."""
        return self.call("residual_jacobian", Q, w, p)

    def jacobian_params(self, Q, w, p):
        """dR/dp, shape (N, P, *B)."""
        return self.call("jacobian_params", Q, w, p)

    def velocity_jacobian(self, Q, w, p):
        """Projection of df/dq' times the basis, shape (N, N, *B)."""
        return self.call("velocity_jacobian", Q, w, p)


def _object_path(key, llvm):
    import llvmlite

    from qvsym.codegen.naming import cache_dir

    digest = hashlib.sha256("\n".join([key, llvmlite.__version__, llvm.get_process_triple(), llvm.get_host_cpu_name(),
                                       llvm.get_host_cpu_features().flatten()]).encode()).hexdigest()[:24]
    return Path(cache_dir()) / "hb" / f"closed_form_{digest}.o"


def _cached_object(key, llvm):
    """Object code compiled earlier for ``key`` on this CPU (None if absent or damaged)."""
    try:
        data = _object_path(key, llvm).read_bytes()
    except OSError:  # fallback: no cached object code: compile again
        return None
    head, _, digest = data.rpartition(b"\nqvsym-sha256:")
    if hashlib.sha256(head).hexdigest().encode() != digest.strip():
        return None  # torn or edited: compile again
    return head


def _store_object(key, llvm, obj):
    from qvsym.atomic import write_bytes_atomic

    path = _object_path(key, llvm)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(path, obj + b"\nqvsym-sha256:" + hashlib.sha256(obj).hexdigest().encode())
    except OSError as exc:  # fallback: a read-only cache costs the next process a compilation, nothing else
        log.debug("qvsym: could not cache compiled closed form (%s)", exc)


def compiled_module(module):
    """The :class:`CompiledHarmonic` of a generated harmonic module (compiled lazily, on the
    first call of each function), or None when nothing can be compiled here (no llvmlite,
    ``QVSYM_NO_NUMBA``). Memoized per module file and fingerprint."""
    key = (getattr(module, "__file__", None) or id(module), getattr(module, "FINGERPRINT", ""),
           getattr(module, "HARMONICS", 0), getattr(module, "SUBHARMONIC", 1))
    if key in _MODULES:
        return _MODULES[key]
    ok, why = available()
    result = None
    if not ok:
        log.debug("qvsym: closed form not compiled (%s)", why)
    elif getattr(module, "KIND", None) == "harmonic" and getattr(module, "__file__", None):
        result = CompiledHarmonic(module)
    _MODULES[key] = result
    return result
