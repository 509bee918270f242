"""One small program, three languages: the instruction list the planner is generated from.

A :class:`Module` is a list of :class:`Function` s over real and integer scalars and fixed-size
arrays, with assignments, ``if``, counted ``for`` loops, calls and returns: the subset that C99
and IEC 61131-3 Structured Text share. It is emitted three ways, from the same statements:

- :func:`c_source`: C99 ``static`` functions on ``double`` and ``int`` (``<math.h>`` only, no
  allocation, no globals);
- :func:`structured_text`: an IEC 61131-3 ``FUNCTION`` per function (``LREAL``, ``DINT``,
  arrays passed ``VAR_IN_OUT``);
- :func:`python_source`: Python functions on lists, executed by the tests, so that the
  arithmetic the Structured Text performs is run and compared with the compiled C.

:func:`from_casadi` turns a CasADi ``Function`` (its SX algorithm, one instruction per
operation) into such a function, so that expressions built once in CasADi become plain code.
"""

from __future__ import annotations

import keyword
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Union

import casadi as ca

from crane_ocp.errors import InvalidParameterError

__all__ = ["Const", "Name", "Index", "Unary", "Binary", "Select", "Assign", "If", "For",
           "Call", "Break", "Return", "Parameter", "Variable", "Function", "Table", "Module",
           "from_casadi", "c_source", "structured_text", "python_source", "load_python"]


class Operand:
    """Arithmetic on expressions builds expressions: ``a + b``, ``-a``, ``a * 2.0``,
    ``a.lt(b)``, ``a & b`` (Python numbers become :class:`Const`)."""

    def __add__(self, other: Operand | float) -> Binary:
        return Binary("+", self, _operand(other))  # type: ignore[arg-type]

    def __radd__(self, other: float) -> Binary:
        return Binary("+", Const(other), self)  # type: ignore[arg-type]

    def __sub__(self, other: Operand | float) -> Binary:
        return Binary("-", self, _operand(other))  # type: ignore[arg-type]

    def __rsub__(self, other: float) -> Binary:
        return Binary("-", Const(other), self)  # type: ignore[arg-type]

    def __mul__(self, other: Operand | float) -> Binary:
        return Binary("*", self, _operand(other))  # type: ignore[arg-type]

    def __rmul__(self, other: float) -> Binary:
        return Binary("*", Const(other), self)  # type: ignore[arg-type]

    def __truediv__(self, other: Operand | float) -> Binary:
        return Binary("/", self, _operand(other))  # type: ignore[arg-type]

    def __rtruediv__(self, other: float) -> Binary:
        return Binary("/", Const(other), self)  # type: ignore[arg-type]

    def __neg__(self) -> Unary:
        return Unary("neg", self)  # type: ignore[arg-type]

    def __and__(self, other: Operand) -> Binary:
        return Binary("and", self, other)  # type: ignore[arg-type]

    def __or__(self, other: Operand) -> Binary:
        return Binary("or", self, other)  # type: ignore[arg-type]

    def _compare(self, op: str, other: Operand | float) -> Binary:
        return Binary(op, self, _operand(other))  # type: ignore[arg-type]

    def lt(self, other: Operand | float) -> Binary:
        """``self < other``."""
        return self._compare("<", other)

    def le(self, other: Operand | float) -> Binary:
        """``self <= other``."""
        return self._compare("<=", other)

    def gt(self, other: Operand | float) -> Binary:
        """``self > other``."""
        return self._compare(">", other)

    def ge(self, other: Operand | float) -> Binary:
        """``self >= other``."""
        return self._compare(">=", other)

    def equals(self, other: Operand | float) -> Binary:
        """``self == other``."""
        return self._compare("==", other)


def _operand(value: Operand | float) -> Operand:
    return value if isinstance(value, Operand) else Const(value)


@dataclass(frozen=True)
class Const(Operand):
    """A real (``float``) or integer (``int``) literal.

    Parameters
    ----------
    value : float or int
        The literal.
    """

    value: float | int


@dataclass(frozen=True)
class Name(Operand):
    """A scalar variable or parameter.

    Parameters
    ----------
    name : str
        Its name.
    """

    name: str


@dataclass(frozen=True)
class Index(Operand):
    """Element ``index`` (an integer expression, from 0) of the array ``array``.

    Parameters
    ----------
    array : str
        The array's name.
    index : Expression
        Integer position, from 0.
    """

    array: str
    index: Expression


@dataclass(frozen=True)
class Unary(Operand):
    """``op(operand)``: ``neg``, ``not``, ``real`` (an integer as a real), or an elementary
    function of :data:`FUNCTIONS`.

    Parameters
    ----------
    op : str
        The operation.
    operand : Expression
    """

    op: str
    operand: Expression


@dataclass(frozen=True)
class Binary(Operand):
    """``left op right``: arithmetic, a comparison, ``and``/``or``, ``pow``, ``fmin``, ``fmax``.

    Parameters
    ----------
    op : str
        The operator (a key of :data:`OPERATORS` or :data:`CALLS`).
    left, right : Expression
    """

    op: str
    left: Expression
    right: Expression


@dataclass(frozen=True)
class Select(Operand):
    """``if_true`` where ``condition`` holds, else ``if_false`` (both evaluated).

    Parameters
    ----------
    condition, if_true, if_false : Expression
    """

    condition: Expression
    if_true: Expression
    if_false: Expression


Expression = Union[Const, Name, Index, Unary, Binary, Select]  # noqa: UP007 - a runtime alias


@dataclass(frozen=True)
class Assign:
    """``target := value``.

    Parameters
    ----------
    target : Name or Index
    value : Expression
    """

    target: Name | Index
    value: Expression


@dataclass(frozen=True)
class If:
    """``if condition then body else orelse``.

    Parameters
    ----------
    condition : Expression
    body, orelse : tuple of Statement
    """

    condition: Expression
    body: tuple[Statement, ...]
    orelse: tuple[Statement, ...] = ()


@dataclass(frozen=True)
class For:
    """``for counter from start while counter < stop, step 1`` (``counter`` an integer local).

    Parameters
    ----------
    counter : str
        An integer local.
    start, stop : Expression
        Integer bounds (``stop`` excluded).
    body : tuple of Statement
    """

    counter: str
    start: Expression
    stop: Expression
    body: tuple[Statement, ...]


@dataclass(frozen=True)
class Call:
    """Call ``function`` with ``arguments`` (array names as :class:`Name`, or scalar
    expressions), storing its integer result in ``result`` (an integer local) if given.

    Parameters
    ----------
    function : str
        The called function.
    arguments : tuple of Expression
        Array names (:class:`Name`) or scalar expressions, in parameter order.
    result : Name, optional
        Integer local for the returned status.
    """

    function: str
    arguments: tuple[Expression, ...]
    result: Name | None = None


@dataclass(frozen=True)
class Break:
    """Leave the innermost ``for`` loop."""


@dataclass(frozen=True)
class Return:
    """Return the integer ``value`` (a status) from the function.

    Parameters
    ----------
    value : Expression
    """

    value: Expression


Statement = Union[Assign, If, For, Call, Break, Return]  # noqa: UP007 - a runtime alias


@dataclass(frozen=True)
class Parameter:
    """A function parameter: a real or integer scalar (read only) or an array of ``size``
    reals (``writes`` tells whether the function writes it).

    Parameters
    ----------
    name : str
    size : int, optional
        Array length; ``None`` for a scalar.
    integer : bool
        Integer (else real).
    writes : bool
        Whether the function writes the array.
    """

    name: str
    size: int | None = None
    integer: bool = False
    writes: bool = False


@dataclass(frozen=True)
class Variable:
    """A local: a real or integer scalar, or an array of ``size`` reals.

    Parameters
    ----------
    name : str
    size : int, optional
        Array length; ``None`` for a scalar.
    integer : bool
        Integer (else real).
    """

    name: str
    size: int | None = None
    integer: bool = False


@dataclass(frozen=True)
class Function:
    """A function returning an integer status.

    Parameters
    ----------
    name : str
    parameters : tuple of Parameter
    locals : tuple of Variable
    body : tuple of Statement
    doc : str
        A comment written above it.
    """

    name: str
    parameters: tuple[Parameter, ...]
    locals: tuple[Variable, ...]
    body: tuple[Statement, ...]
    doc: str = ""


@dataclass(frozen=True)
class Table:
    """A constant array (read with :class:`Index`), shared by every function.

    Parameters
    ----------
    name : str
    values : tuple of float
    integer : bool
        Integer entries (else real).
    """

    name: str
    values: tuple[float, ...]
    integer: bool = False


@dataclass(frozen=True)
class Module:
    """Constant tables, then functions in call order: each calls only those before it.

    Parameters
    ----------
    functions : tuple of Function
    tables : tuple of Table
    """

    functions: tuple[Function, ...] = field(default_factory=tuple)
    tables: tuple[Table, ...] = field(default_factory=tuple)


#: Elementary functions and their spellings in C, Structured Text and Python.
FUNCTIONS: dict[str, tuple[str, str, str]] = {
    "sin": ("sin", "SIN", "math.sin"), "cos": ("cos", "COS", "math.cos"),
    "tan": ("tan", "TAN", "math.tan"), "asin": ("asin", "ASIN", "math.asin"),
    "acos": ("acos", "ACOS", "math.acos"), "atan": ("atan", "ATAN", "math.atan"),
    "sqrt": ("sqrt", "SQRT", "math.sqrt"), "exp": ("exp", "EXP", "math.exp"),
    "log": ("log", "LN", "math.log"), "fabs": ("fabs", "ABS", "abs"),
}
#: Binary operators: C, Structured Text, Python, and whether the result is a truth value.
OPERATORS: dict[str, tuple[str, str, str]] = {
    "+": ("+", "+", "+"), "-": ("-", "-", "-"), "*": ("*", "*", "*"), "/": ("/", "/", "/"),
    "<": ("<", "<", "<"), "<=": ("<=", "<=", "<="), ">": (">", ">", ">"),
    ">=": (">=", ">=", ">="), "==": ("==", "=", "=="), "!=": ("!=", "<>", "!="),
    "and": ("&&", "AND", "and"), "or": ("||", "OR", "or"),
}
#: Two-argument functions: C, Structured Text, Python.
CALLS: dict[str, tuple[str, str, str]] = {
    "pow": ("pow", "EXPT", "math.pow"), "fmin": ("fmin", "MIN", "min"),
    "fmax": ("fmax", "MAX", "max"),
}
TRUTH = {"<", "<=", ">", ">=", "==", "!=", "and", "or", "not"}
#: Words no name may be: reserved in C99, Structured Text or Python.
RESERVED = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "by", "to", "of", "end_if", "end_for",
    "then", "elsif", "var", "end_var", "function", "end_function", "array", "true", "false",
    "mod", "not", "and", "or", "xor", "exit", "real", "lreal", "dint", "bool", "at",
    "task", "step", "type", "from", "with", "on", "in", "is", "as", "sel", "abs", "min", "max",
    "sin", "cos", "tan", "sqrt", "exp", "ln", "log", "expt", "math",
} | set(keyword.kwlist)


def _check_name(name: str) -> str:
    if not name.isidentifier() or name.lower() in RESERVED or name.startswith("_"):
        raise InvalidParameterError("name", "must be an identifier that no target language "
                                    "reserves", name)
    return name


def _real_literal(value: float, *, structured: bool) -> str:
    if not math.isfinite(value):
        raise InvalidParameterError("constant", "must be finite", value)
    text = repr(float(value))
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    literal = mantissa + (("E" if structured else "e") + exponent if exponent else "")
    return f"({literal})" if value < 0 else literal


# ---------------------------------------------------------------- expressions, three languages


def _expression(node: Expression, language: int, tables: frozenset[str] = frozenset()) -> str:
    """``node`` in C (0), Structured Text (1) or Python (2); in Structured Text an element of
    one of the constant ``tables`` is a call of the table's function."""
    def recur(child: Expression) -> str:
        return _expression(child, language, tables)

    if isinstance(node, Const):
        if isinstance(node.value, int):
            return str(int(node.value)) if node.value >= 0 else f"({int(node.value)})"
        return _real_literal(node.value, structured=language == 1)
    if isinstance(node, Name):
        return node.name
    if isinstance(node, Index):
        if language == 1 and node.array in tables:
            return f"{node.array}({recur(node.index)})"
        return f"{node.array}[{recur(node.index)}]"
    if isinstance(node, Unary):
        if node.op == "neg":
            return f"(-{recur(node.operand)})"
        if node.op == "not":
            return ("(!{})", "(NOT {})", "(not {})")[language].format(recur(node.operand))
        if node.op == "real":
            return ("((double)({}))", "DINT_TO_LREAL({})", "float({})")[language].format(
                recur(node.operand))
        return f"{FUNCTIONS[node.op][language]}({recur(node.operand)})"
    if isinstance(node, Binary):
        if node.op in CALLS:
            return f"{CALLS[node.op][language]}({recur(node.left)}, {recur(node.right)})"
        return f"({recur(node.left)} {OPERATORS[node.op][language]} {recur(node.right)})"
    if isinstance(node, Select):
        condition, yes, no = recur(node.condition), recur(node.if_true), recur(node.if_false)
        if language == 0:
            return f"({condition} ? {yes} : {no})"
        if language == 1:
            return f"SEL({condition}, {no}, {yes})"
        return f"({yes} if {condition} else {no})"
    raise TypeError(f"not an expression: {node!r}")


# ---------------------------------------------------------------- C99


def _c_statements(statements: Iterable[Statement], depth: int) -> list[str]:
    pad = "    " * depth
    lines: list[str] = []
    for statement in statements:
        if isinstance(statement, Assign):
            lines.append(f"{pad}{_expression(statement.target, 0)} = "
                         f"{_expression(statement.value, 0)};")
        elif isinstance(statement, If):
            lines.append(f"{pad}if ({_expression(statement.condition, 0)}) {{")
            lines += _c_statements(statement.body, depth + 1)
            if statement.orelse:
                lines.append(f"{pad}}} else {{")
                lines += _c_statements(statement.orelse, depth + 1)
            lines.append(f"{pad}}}")
        elif isinstance(statement, For):
            counter = statement.counter
            lines.append(f"{pad}for ({counter} = {_expression(statement.start, 0)}; "
                         f"{counter} < {_expression(statement.stop, 0)}; ++{counter}) {{")
            lines += _c_statements(statement.body, depth + 1)
            lines.append(f"{pad}}}")
        elif isinstance(statement, Call):
            call = (f"{statement.function}("
                    + ", ".join(_expression(a, 0) for a in statement.arguments) + ")")
            target = f"{statement.result.name} = " if statement.result else "(void)"
            lines.append(f"{pad}{target}{call};")
        elif isinstance(statement, Break):
            lines.append(f"{pad}break;")
        elif isinstance(statement, Return):
            lines.append(f"{pad}return {_expression(statement.value, 0)};")
        else:
            raise TypeError(f"not a statement: {statement!r}")
    return lines


def c_source(module: Module, *, prefix: str = "static ") -> str:
    """The module as C99 functions (``prefix`` before each: ``static`` by default).

    Parameters
    ----------
    module : Module
    prefix : str
        Storage class written before each function.

    Returns
    -------
    str
    """
    blocks = []
    for table in module.tables:
        kind = "int" if table.integer else "double"
        values = ", ".join(_expression(Const(int(v) if table.integer else float(v)), 0)
                           for v in table.values)
        blocks.append(f"static const {kind} {_check_name(table.name)}[{len(table.values)}] = "
                      f"{{{values}}};")
    for function in module.functions:
        parameters = []
        for p in function.parameters:
            kind = "int" if p.integer else "double"
            if p.size is None:
                parameters.append(f"{kind} {_check_name(p.name)}")
            else:
                const = "" if p.writes else "const "
                parameters.append(f"{const}{kind} *{_check_name(p.name)}")
        head = (f"{prefix}int {_check_name(function.name)}("
                + (", ".join(parameters) or "void") + ")")
        lines = [f"/* {function.doc} */"] if function.doc else []
        lines += [head, "{"]
        for v in function.locals:
            kind = "int" if v.integer else "double"
            size = f"[{v.size}]" if v.size is not None else ""
            lines.append(f"    {kind} {_check_name(v.name)}{size};")
        lines += _c_statements(function.body, 1)
        lines.append("}")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) + "\n"


# ---------------------------------------------------------------- IEC 61131-3 Structured Text


def _st_statements(statements: Iterable[Statement], depth: int, function: str,
                    tables: frozenset[str]) -> list[str]:
    pad = "    " * depth
    lines: list[str] = []
    for statement in statements:
        if isinstance(statement, Assign):
            lines.append(f"{pad}{_expression(statement.target, 1, tables)} := "
                         f"{_expression(statement.value, 1, tables)};")
        elif isinstance(statement, If):
            lines.append(f"{pad}IF {_expression(statement.condition, 1, tables)} THEN")
            lines += _st_statements(statement.body, depth + 1, function, tables)
            if statement.orelse:
                lines.append(f"{pad}ELSE")
                lines += _st_statements(statement.orelse, depth + 1, function, tables)
            lines.append(f"{pad}END_IF;")
        elif isinstance(statement, For):
            start = _expression(statement.start, 1, tables)
            lines.append(f"{pad}FOR {statement.counter} := {start} "
                         f"TO {_expression(statement.stop, 1, tables)} - 1 DO")
            lines += _st_statements(statement.body, depth + 1, function, tables)
            lines.append(f"{pad}END_FOR;")
        elif isinstance(statement, Call):
            arguments = ", ".join(_expression(a, 1, tables) for a in statement.arguments)
            target = statement.result.name if statement.result else "ignored"
            lines.append(f"{pad}{target} := {statement.function}({arguments});")
        elif isinstance(statement, Break):
            lines.append(f"{pad}EXIT;")
        elif isinstance(statement, Return):
            lines.append(f"{pad}{function} := {_expression(statement.value, 1, tables)};")
            lines.append(f"{pad}RETURN;")
        else:
            raise TypeError(f"not a statement: {statement!r}")
    return lines


def _st_type(size: int | None, integer: bool) -> str:
    kind = "DINT" if integer else "LREAL"
    return kind if size is None else f"ARRAY[0..{size - 1}] OF {kind}"


def structured_text(module: Module) -> str:
    """The module as IEC 61131-3 ``FUNCTION`` s (arrays ``VAR_IN_OUT``, scalars ``VAR_INPUT``).

    Parameters
    ----------
    module : Module

    Returns
    -------
    str
    """
    blocks = []
    tables = frozenset(table.name for table in module.tables)
    for table in module.tables:
        # a function with a CASE, not an array initializer: parsers such as blark take
        # minutes over long initializer lists
        kind = _st_type(None, table.integer)
        lines = [f"(* constant table of {len(table.values)} entries *)",
                 f"FUNCTION {table.name} : {kind}", "VAR_INPUT", "    index : DINT;", "END_VAR",
                 f"{table.name} := {_expression(Const(0 if table.integer else 0.0), 1)};",
                 "CASE index OF"]
        lines += [f"    {i}: {table.name} := "
                  f"{_expression(Const(int(v) if table.integer else float(v)), 1)};"
                  for i, v in enumerate(table.values)]
        lines += ["END_CASE;", "END_FUNCTION"]
        blocks.append("\n".join(lines))
    for function in module.functions:
        lines = [f"(* {function.doc} *)"] if function.doc else []
        lines.append(f"FUNCTION {function.name} : DINT")
        scalars = [p for p in function.parameters if p.size is None]
        arrays = [p for p in function.parameters if p.size is not None]
        if scalars:
            lines.append("VAR_INPUT")
            lines += [f"    {p.name} : {_st_type(None, p.integer)};" for p in scalars]
            lines.append("END_VAR")
        if arrays:
            lines.append("VAR_IN_OUT")
            lines += [f"    {p.name} : {_st_type(p.size, p.integer)};" for p in arrays]
            lines.append("END_VAR")
        lines.append("VAR")
        lines += [f"    {v.name} : {_st_type(v.size, v.integer)};" for v in function.locals]
        lines.append("    ignored : DINT;")
        lines.append("END_VAR")
        lines += _st_statements(function.body, 1, function.name, tables)
        lines.append("END_FUNCTION")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) + "\n"


# ---------------------------------------------------------------- Python (what the tests run)


def _py_statements(statements: Iterable[Statement], depth: int) -> list[str]:
    pad = "    " * depth
    lines: list[str] = []
    for statement in statements:
        if isinstance(statement, Assign):
            lines.append(f"{pad}{_expression(statement.target, 2)} = "
                         f"{_expression(statement.value, 2)}")
        elif isinstance(statement, If):
            lines.append(f"{pad}if {_expression(statement.condition, 2)}:")
            lines += _py_statements(statement.body, depth + 1) or [f"{pad}    pass"]
            if statement.orelse:
                lines.append(f"{pad}else:")
                lines += _py_statements(statement.orelse, depth + 1)
        elif isinstance(statement, For):
            lines.append(f"{pad}for {statement.counter} in range("
                         f"{_expression(statement.start, 2)}, "
                         f"{_expression(statement.stop, 2)}):")
            lines += _py_statements(statement.body, depth + 1) or [f"{pad}    pass"]
        elif isinstance(statement, Call):
            call = (f"{statement.function}("
                    + ", ".join(_expression(a, 2) for a in statement.arguments) + ")")
            target = f"{statement.result.name} = " if statement.result else ""
            lines.append(f"{pad}{target}{call}")
        elif isinstance(statement, Break):
            lines.append(f"{pad}break")
        elif isinstance(statement, Return):
            lines.append(f"{pad}return {_expression(statement.value, 2)}")
        else:
            raise TypeError(f"not a statement: {statement!r}")
    return lines


def python_source(module: Module) -> str:
    """The module as Python functions on lists (real division and ``math`` as in C).

    Parameters
    ----------
    module : Module

    Returns
    -------
    str
    """
    blocks = ["import math"]
    for table in module.tables:
        values = ", ".join(repr(int(v) if table.integer else float(v)) for v in table.values)
        blocks.append(f"{table.name} = [{values}]")
    for function in module.functions:
        lines = [f"def {function.name}(" + ", ".join(p.name for p in function.parameters)
                 + "):"]
        for v in function.locals:
            zero = "0" if v.integer else "0.0"
            value = zero if v.size is None else f"[{zero}] * {v.size}"
            lines.append(f"    {v.name} = {value}")
        lines += _py_statements(function.body, 1)
        lines.append("    return 0")
        blocks.append("\n".join(lines))
    return "\n\n\n".join(blocks) + "\n"


def load_python(module: Module) -> dict[str, Callable[..., int]]:
    """The module's functions, compiled from :func:`python_source`, by name.

    Parameters
    ----------
    module : Module

    Returns
    -------
    dict of str to callable
    """
    namespace: dict[str, object] = {}
    exec(compile(python_source(module), "<crane_ocp.codegen>", "exec"), namespace)  # noqa: S102
    return {f.name: namespace[f.name] for f in module.functions}  # type: ignore[misc]


# ---------------------------------------------------------------- CasADi SX algorithms


_CASADI_UNARY = {ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_ASIN: "asin",
                 ca.OP_ACOS: "acos", ca.OP_ATAN: "atan", ca.OP_SQRT: "sqrt", ca.OP_EXP: "exp",
                 ca.OP_LOG: "log", ca.OP_FABS: "fabs"}
_CASADI_BINARY = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/",
                  ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow", ca.OP_FMIN: "fmin",
                  ca.OP_FMAX: "fmax", ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "==",
                  ca.OP_NE: "!="}


def from_casadi(function: ca.Function, name: str, *, work: str = "work") -> Function:
    """The SX algorithm of ``function`` as a :class:`Function` named ``name``: one assignment
    per CasADi instruction, on a local work array.

    Each input and output becomes an array parameter of its dense size (inputs read,
    outputs written, named as in ``function``); sparse outputs are written densely (zeros
    outside the pattern).

    Parameters
    ----------
    function : casadi.Function
        An SX function (``casadi.Function`` of ``SX`` expressions).
    name : str
        Name of the generated function.
    work : str
        Name of its work array.

    Returns
    -------
    Function

    Raises
    ------
    InvalidParameterError
        For a function that is not SX or uses an operation outside the shared subset.
    """
    if not function.is_a("SXFunction"):
        raise InvalidParameterError("function", "must be an SX function", function.name())
    inputs = [function.name_in(i) for i in range(function.n_in())]
    outputs = [function.name_out(i) for i in range(function.n_out())]
    input_nz = [function.sparsity_in(i) for i in range(function.n_in())]
    output_nz = [function.sparsity_out(i) for i in range(function.n_out())]
    in_triplets = [sparsity.get_triplet() for sparsity in input_nz]
    out_triplets = [sparsity.get_triplet() for sparsity in output_nz]
    w = work

    def slot(k: int) -> Index:
        return Index(w, Const(k))

    body: list[Statement] = []
    for i, sparsity in enumerate(output_nz):   # dense outputs: zeros outside the pattern
        if sparsity.nnz() < sparsity.numel():
            body += [Assign(Index(outputs[i], Const(k)), Const(0.0))
                     for k in range(sparsity.numel())]
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        args = function.instruction_input(k)
        out = function.instruction_output(k)
        if op == ca.OP_INPUT:
            dense = _dense_index(input_nz[args[0]], args[1], in_triplets[args[0]])
            body.append(Assign(slot(out[0]), Index(inputs[args[0]], Const(dense))))
        elif op == ca.OP_OUTPUT:
            dense = _dense_index(output_nz[out[0]], out[1], out_triplets[out[0]])
            body.append(Assign(Index(outputs[out[0]], Const(dense)), slot(args[0])))
        elif op == ca.OP_CONST:
            body.append(Assign(slot(out[0]), Const(float(function.instruction_constant(k)))))
        elif op == ca.OP_ASSIGN:
            body.append(Assign(slot(out[0]), slot(args[0])))
        elif op == ca.OP_NEG:
            body.append(Assign(slot(out[0]), Unary("neg", slot(args[0]))))
        elif op == ca.OP_SQ:
            body.append(Assign(slot(out[0]), Binary("*", slot(args[0]), slot(args[0]))))
        elif op == ca.OP_TWICE:
            body.append(Assign(slot(out[0]), Binary("+", slot(args[0]), slot(args[0]))))
        elif op == ca.OP_INV:
            body.append(Assign(slot(out[0]), Binary("/", Const(1.0), slot(args[0]))))
        elif op in _CASADI_UNARY:
            body.append(Assign(slot(out[0]), Unary(_CASADI_UNARY[op], slot(args[0]))))
        elif op in _CASADI_BINARY:
            value: Expression = Binary(_CASADI_BINARY[op], slot(args[0]), slot(args[1]))
            if _CASADI_BINARY[op] in TRUTH:
                value = Select(value, Const(1.0), Const(0.0))
            body.append(Assign(slot(out[0]), value))
        elif op == ca.OP_SIGN:
            x = slot(args[0])
            body.append(Assign(slot(out[0]), Select(x.gt(0.0), Const(1.0), Select(
                x.lt(0.0), Const(-1.0), Const(0.0)))))
        elif op == ca.OP_NOT:
            body.append(Assign(slot(out[0]), Select(Binary("==", slot(args[0]), Const(0.0)),
                                                    Const(1.0), Const(0.0))))
        elif op in (ca.OP_AND, ca.OP_OR):
            both = Binary("and" if op == ca.OP_AND else "or",
                          Binary("!=", slot(args[0]), Const(0.0)),
                          Binary("!=", slot(args[1]), Const(0.0)))
            body.append(Assign(slot(out[0]), Select(both, Const(1.0), Const(0.0))))
        elif op == ca.OP_IF_ELSE_ZERO:
            body.append(Assign(slot(out[0]), Select(Binary("!=", slot(args[0]), Const(0.0)),
                                                    slot(args[1]), Const(0.0))))
        else:
            raise InvalidParameterError(
                "function", f"operation {op} is outside what C99 and Structured Text share here",
                function.name())
    body.append(Return(Const(0)))
    parameters = tuple(Parameter(_check_name(n), size=max(input_nz[i].numel(), 1))
                       for i, n in enumerate(inputs))
    parameters += tuple(Parameter(_check_name(n), size=max(output_nz[i].numel(), 1),
                                  writes=True) for i, n in enumerate(outputs))
    return Function(_check_name(name), parameters,
                    (Variable(_check_name(w), size=max(function.sz_w(), 1)),), tuple(body),
                    doc=f"generated from the CasADi function {function.name()}")


def _dense_index(sparsity: ca.Sparsity, nonzero: int,
                 triplet: Sequence[Sequence[int]]) -> int:
    """Column-major dense position of nonzero ``nonzero`` of ``sparsity``."""
    rows, columns = triplet
    return int(columns[nonzero]) * sparsity.size1() + int(rows[nonzero])
