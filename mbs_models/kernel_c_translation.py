"""The generated kernel text (:mod:`mbs_models.codegen`: straight-line float arithmetic, ``if``/``elif``/``else``,
``cos``/``sin``/``floor``/``int``, float arrays indexed by constants or truncated floats, module-level tables)
translated to C functions, parsed with :mod:`ast`, for :mod:`mbs_models.kernel_native`. Every binary operation
keeps the text's order and grouping, so with ``-ffp-contract=off`` the results equal numba's to the last bit;
anything outside the subset raises :class:`Unsupported`."""
from __future__ import annotations

import ast

_C_FUNCTIONS = {"cos": "cos", "sin": "sin", "floor": "floor", "sqrt": "sqrt", "exp": "exp", "tanh": "tanh",
                "abs": "fabs", "atan2": "atan2"}


class Unsupported(ValueError):
    """The kernel text holds a construct this translator does not know (the numba functions are used)."""


class _Function:
    """One generated function: ``scalars`` float parameters (read from x[]), then arrays (a[k]; 2-D ones
    indexed row-major with their row length n1[k])."""

    def __init__(self, node: ast.FunctionDef, scalars: int, dims: tuple[int, ...], tables: dict[str, int]):
        names = [a.arg for a in node.args.args]
        if len(names) != scalars + len(dims):
            raise Unsupported(f"{node.name}: {len(names)} parameters, expected {scalars} + {len(dims)}")
        self.node, self.tables = node, tables
        self.scalars = names[:scalars]
        self.arrays = dict(zip(names[scalars:], range(len(dims))))
        self.dims = dict(zip(names[scalars:], dims))
        self.locals: list[str] = []
        self.returns: int | None = None
        self.c_name = node.name

    # --- names --------------------------------------------------------------------------------------------
    def _local(self, name: str) -> str:
        if name in self.arrays or name in self.tables:
            raise Unsupported(f"assignment to the array {name}")
        if name not in self.scalars and name not in self.locals:
            self.locals.append(name)
        return "v_" + name

    # --- expressions --------------------------------------------------------------------------------------
    def expr(self, e) -> str:
        if isinstance(e, ast.Constant) and isinstance(e.value, (int, float)) and not isinstance(e.value, bool):
            return repr(float(e.value))
        if isinstance(e, ast.Name):
            if e.id in self.scalars or e.id in self.locals:
                return "v_" + e.id
            raise Unsupported(f"the name {e.id} is read before it is assigned (or is an array)")
        if isinstance(e, ast.BinOp):
            ops = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
            if type(e.op) not in ops:
                raise Unsupported(f"operator {type(e.op).__name__}")
            return f"({self.expr(e.left)} {ops[type(e.op)]} {self.expr(e.right)})"
        if isinstance(e, ast.UnaryOp):
            if isinstance(e.op, ast.USub):
                return f"(-{self.expr(e.operand)})"
            if isinstance(e.op, ast.UAdd):
                return self.expr(e.operand)
            if isinstance(e.op, ast.Not):
                return f"(!{self.cond(e.operand)})"
            raise Unsupported(f"unary {type(e.op).__name__}")
        if isinstance(e, ast.Call) and isinstance(e.func, ast.Name) and not e.keywords:
            name, args = e.func.id, [self.expr(a) for a in e.args]
            if name == "int" and len(args) == 1:
                return f"trunc({args[0]})"
            if name in ("min", "max") and len(args) == 2:  # Python's: the first unless the second is beyond it
                op = "<" if name == "min" else ">"
                return f"(({args[1]}) {op} ({args[0]}) ? ({args[1]}) : ({args[0]}))"
            if name in _C_FUNCTIONS:
                return f"{_C_FUNCTIONS[name]}({', '.join(args)})"
            raise Unsupported(f"call of {name}")
        if isinstance(e, ast.Subscript):
            return self.element(e)
        if isinstance(e, ast.IfExp):
            return f"({self.cond(e.test)} ? {self.expr(e.body)} : {self.expr(e.orelse)})"
        raise Unsupported(f"expression {type(e).__name__}")

    def index(self, e) -> str:
        return f"(Py_ssize_t)({self.expr(e)})"

    def element(self, e: ast.Subscript) -> str:
        if not isinstance(e.value, ast.Name):
            raise Unsupported("subscript of an expression")
        name, s = e.value.id, e.slice
        if name in self.tables:  # a table index from a state: kept inside the table even if the state is not finite
            return f"T_{name}[table_index({self.expr(s)}, {self.tables[name]})]"
        if name not in self.arrays:
            raise Unsupported(f"subscript of {name}")
        k = self.arrays[name]
        if self.dims[name] == 1:
            return f"a[{k}][{self.index(s)}]"
        if isinstance(s, ast.Tuple) and len(s.elts) == 2:
            return f"a[{k}][{self.index(s.elts[0])} * n1[{k}] + {self.index(s.elts[1])}]"
        raise Unsupported(f"2-D subscript of {name}")

    def cond(self, e) -> str:
        if isinstance(e, ast.Compare):
            ops = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
            parts, left = [], self.expr(e.left)
            for op, right in zip(e.ops, e.comparators):
                if type(op) not in ops:
                    raise Unsupported(f"comparison {type(op).__name__}")
                r = self.expr(right)
                parts.append(f"({left} {ops[type(op)]} {r})")
                left = r
            return "(" + " && ".join(parts) + ")"
        if isinstance(e, ast.BoolOp):
            op = " && " if isinstance(e.op, ast.And) else " || "
            return "(" + op.join(self.cond(v) for v in e.values) + ")"
        if isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.Not):
            return f"(!{self.cond(e.operand)})"
        return f"({self.expr(e)} != 0.0)"

    # --- statements ---------------------------------------------------------------------------------------
    def target(self, t) -> str:
        if isinstance(t, ast.Name):
            return self._local(t.id)
        if isinstance(t, ast.Subscript):
            return self.element(t)
        raise Unsupported(f"assignment target {type(t).__name__}")

    def _whole_array(self, t) -> str | None:
        """``A[:, :]`` or ``A[:]``: the array's name, else None."""
        if not (isinstance(t, ast.Subscript) and isinstance(t.value, ast.Name) and t.value.id in self.arrays):
            return None
        parts = t.slice.elts if isinstance(t.slice, ast.Tuple) else [t.slice]
        if all(isinstance(p, ast.Slice) and p.lower is None and p.upper is None and p.step is None for p in parts):
            return t.value.id
        return None

    def statements(self, body, indent: int, out: list[str]) -> None:
        pad = "    " * indent
        for s in body:
            if isinstance(s, ast.Assign) and len(s.targets) == 1:
                whole = self._whole_array(s.targets[0])
                if whole is not None:
                    k = self.arrays[whole]
                    out.append(f"{pad}for (Py_ssize_t i_ = 0; i_ < len[{k}]; i_++) a[{k}][i_] = {self.expr(s.value)};")
                    continue
                value = self.expr(s.value)  # the value first: a new local is declared by its target
                out.append(f"{pad}{self.target(s.targets[0])} = {value};")
            elif isinstance(s, ast.AugAssign):
                ops = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
                if type(s.op) not in ops:
                    raise Unsupported(f"augmented {type(s.op).__name__}")
                if isinstance(s.target, ast.Name) and s.target.id not in self.locals + self.scalars:
                    raise Unsupported(f"{s.target.id} updated before it is assigned")
                target = self.target(s.target)
                # x op= y is x = x op y: written so, the grouping is the text's
                out.append(f"{pad}{target} = ({target} {ops[type(s.op)]} {self.expr(s.value)});")
            elif isinstance(s, ast.If):
                out.append(f"{pad}if {self.cond(s.test)} {{")
                self.statements(s.body, indent + 1, out)
                if s.orelse:
                    out.append(f"{pad}}} else {{")
                    self.statements(s.orelse, indent + 1, out)
                out.append(f"{pad}}}")
            elif isinstance(s, ast.Return):
                if isinstance(s.value, ast.Tuple):
                    if self.returns is not None and self.returns != len(s.value.elts):
                        raise Unsupported("returns of different lengths")
                    self.returns = len(s.value.elts)
                    for k, v in enumerate(s.value.elts):
                        out.append(f"{pad}out[{k}] = {self.expr(v)};")
                elif not (isinstance(s.value, ast.Constant) or (isinstance(s.value, ast.Name)
                                                                and s.value.id in self.arrays)):
                    raise Unsupported("a return that is neither a tuple, a constant nor an argument array")
                out.append(f"{pad}return;")
            elif isinstance(s, ast.Pass):
                continue
            elif isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant):
                continue  # a docstring
            else:
                raise Unsupported(f"statement {type(s).__name__}")

    def source(self) -> str:
        body: list[str] = []
        self.statements(self.node.body, 1, body)
        head = [f"static void k_{self.c_name}(const double *x, double *const *a, const Py_ssize_t *n1, "
                "const Py_ssize_t *len, double *out)", "{",
                "    (void)a; (void)n1; (void)len; (void)out;"]
        head += [f"    double v_{n} = x[{k}];" for k, n in enumerate(self.scalars)]
        if self.locals:
            head.append("    double " + ", ".join(f"v_{n} = 0.0" for n in self.locals) + ";")
        return "\n".join(head + body + ["}", ""])


def _arity_parts(count) -> tuple[int, tuple[int, ...]]:
    floats, arrays = (count, ()) if isinstance(count, int) else count
    if isinstance(arrays, int):
        arrays = (1,) * arrays
    return int(floats), tuple(arrays)


def parameter_counts(source: str) -> dict[str, int]:
    """The number of parameters of each function of the generated ``source``."""
    return {node.name: len(node.args.args) for node in ast.parse(source).body if isinstance(node, ast.FunctionDef)}


def translate(source: str, arity: dict, names: dict[str, str] | None = None) -> tuple[str, dict[str, int | None]]:
    """C text of the functions of ``arity`` in the generated ``source`` (as
    :func:`mbs_models.kernel_cache.load_source` reads it): ``static void k_<name>(x, a, n1, len, out)`` (or
    ``k_<names[name]>``); returns it with each function's number of returned values (None: it returns none).
    Raises :class:`Unsupported` for anything outside the generated subset."""
    tree = ast.parse(source)
    tables: dict[str, int] = {}
    # the index of a table entry: the truncated float, kept within the table (a non-finite or diverged state
    # reads an end entry, never memory outside it; for every index the text can give it is the text's)
    lines = ["static inline Py_ssize_t table_index(double x, Py_ssize_t n)",
             "{", "    if (!(x >= 0.0)) return 0;", "    if (x >= (double)(n - 1)) return n - 1;",
             "    return (Py_ssize_t)x;", "}", ""]
    defs = {}
    for node in tree.body:
        if isinstance(node, (ast.Import, ast.ImportFrom)) or (isinstance(node, ast.Expr)
                                                             and isinstance(node.value, ast.Constant)):
            continue
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name) \
                and isinstance(node.value, ast.Tuple):
            values = []
            for v in node.value.elts:
                if isinstance(v, ast.UnaryOp) and isinstance(v.op, ast.USub) and isinstance(v.operand, ast.Constant):
                    values.append(-float(v.operand.value))
                elif isinstance(v, ast.Constant) and isinstance(v.value, (int, float)):
                    values.append(float(v.value))
                else:
                    raise Unsupported("a table entry that is no number")
            name = node.targets[0].id
            tables[name] = len(values)
            lines.append(f"static const double T_{name}[{max(1, len(values))}] = {{"
                         + ", ".join(repr(v) for v in values) + "};")
            continue
        if isinstance(node, ast.FunctionDef):
            defs[node.name] = node
            continue
        raise Unsupported(f"module-level {type(node).__name__}")
    returns = {}
    for name, count in arity.items():
        if name not in defs:
            raise Unsupported(f"no function {name}")
        floats, dims = _arity_parts(count)
        fn = _Function(defs[name], floats, dims, tables)
        fn.c_name = (names or {}).get(name, name)
        lines.append(fn.source())
        returns[name] = fn.returns
    return "\n".join(lines) + "\n", returns
