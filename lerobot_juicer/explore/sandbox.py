"""Compile LLM-written success checks into callables that can only call the state API.

`compile_success_check(code, names)` takes the text of one `def <name>(init_state, final_state): ...`
and the scene's names. The code is parsed with `ast` and checked against a whitelist, then compiled and
run with empty `__builtins__`. What the whitelist admits:

- one function definition with exactly the parameters `init_state, final_state`: no decorators, no
  defaults, no type parameters; annotations only as the bare names `EnvState` (parameters) and `bool`
  (return), which are removed before compiling, so nothing in the signature runs;
- statements: `return <expr>`, `if`/`elif`/`else`, `<name> = <expr>` (one or more simple local names),
  `pass`, and a docstring as the first statement;
- expressions: `and`/`or`, `not`, unary `-`/`+`, comparisons (`== != < <= > >= is is not`), `a if c else
  b`, constants (bool, None, finite numbers up to 1e6 in size), local names, the two parameters, the
  attribute reads `init_state.gripper_closed` / `final_state.gripper_closed` (`gripper_command`, as
  ScalingUp's prompts spell it, reads the same field: True while the gripper is commanded closed), and
  calls of the state-API predicates (`STATE_API`) whose first argument is `init_state` or
  `final_state` and whose other positional arguments are string constants naming the scene (`"world"`
  and `"robot"` too where the predicate takes them), with the keywords `threshold=` (a number in the
  predicate's range) and, for `check_on_top_of`, `up=` (three numbers).

Everything else is refused with `UnsafeSuccessCode` (a `ValueError`) naming the construct and its line:
imports, attribute access other than the one above, subscripts, lambdas, comprehensions, generators,
loops, `try`/`with`/`raise`/`assert`/`del`/`global`/`nonlocal`, nested definitions, f-strings, walrus,
starred arguments, arithmetic (so `9**9**9` and `"a" * 10**9` cannot be written), strings other than
scene names, and any name that is not a parameter, a local or a predicate (builtins included; names
starting with `_` are refused everywhere). With no loops, no recursion (the function cannot name itself)
and no arithmetic, a check is straight-line code whose work is bounded by its length.

Time limit: the predicates are bound as wrappers that, before each call, check a call budget
(`MAX_CALLS`) and a wall-clock deadline (`time_limit_s`) in the caller's thread; no signals and no
`sys.settrace`, so checks run in any thread and beside debuggers and coverage tools. Text around the
function (markdown fences, prose before or after it) is dropped when it is not Python; Python
statements outside the function are kept and therefore refused.
"""

from __future__ import annotations

import ast
import math
import re
import textwrap
import time
import types
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from lerobot_juicer.envs import state_api
from lerobot_juicer.envs.state_api import EnvState, _key

PARAMETERS = ("init_state", "final_state")
MAX_CODE_CHARS = 8000  # the raw text, fences and prose included
MAX_CODE_LINES = 400  # the raw text; bounds the parse attempts that find where the function ends
MAX_NODES = 1000  # AST nodes of the extracted code
MAX_DEPTH = 40  # AST nesting
MAX_CALLS = 100  # predicate calls per evaluation
MAX_NUMBER = 1e6
MAX_STRING = 200
_SPECIAL = ("world", "robot")  # names the contact predicates accept besides the scene's


class UnsafeSuccessCode(ValueError):  # noqa: N818 (the public name of issue 16)
    """The code does something other than combine state-API calls on the scene's names."""


class SuccessCheckError(RuntimeError):
    """A compiled check failed while running: budget or deadline exceeded, an error, or a non-bool."""


@dataclass(frozen=True)
class _Signature:
    names: int  # positional name arguments after the state
    keywords: dict[str, tuple[float, float] | str] = field(default_factory=dict)  # range, or "vector"
    special: tuple[int, ...] = ()  # positions (0-based among the names) that may be "world"/"robot"


_BOOL_CHECK = _Signature(1)
STATE_API: dict[str, tuple[Callable[..., bool], _Signature]] = {
    "check_contact": (state_api.check_contact, _Signature(2, special=(0, 1))),
    "check_activated": (state_api.check_activated, _BOOL_CHECK),
    "check_deactivated": (state_api.check_deactivated, _BOOL_CHECK),
    "check_opened": (state_api.check_opened, _BOOL_CHECK),
    "check_closed": (state_api.check_closed, _BOOL_CHECK),
    "check_on_top_of": (
        state_api.check_on_top_of,
        _Signature(2, {"threshold": (-1.0, 1.0), "up": "vector"}, special=(1,)),
    ),
    "check_inside": (state_api.check_inside, _Signature(2, {"threshold": (0.0, 1.0)})),
}
STATE_ATTRIBUTES = {"gripper_closed": "gripper_closed", "gripper_command": "gripper_closed"}

# Reasons for constructs that are never allowed; anything neither here nor handled is refused too.
_REFUSED: dict[type, str] = {
    ast.Import: "imports are not allowed",
    ast.ImportFrom: "imports are not allowed",
    ast.Lambda: "lambdas are not allowed",
    ast.ListComp: "comprehensions are not allowed",
    ast.SetComp: "comprehensions are not allowed",
    ast.DictComp: "comprehensions are not allowed",
    ast.GeneratorExp: "generator expressions are not allowed",
    ast.While: "loops are not allowed",
    ast.For: "loops are not allowed",
    ast.AsyncFor: "loops are not allowed",
    ast.FunctionDef: "nested function definitions are not allowed",
    ast.AsyncFunctionDef: "nested function definitions are not allowed",
    ast.ClassDef: "class definitions are not allowed",
    ast.Global: "global declarations are not allowed",
    ast.Nonlocal: "nonlocal declarations are not allowed",
    ast.Try: "try statements are not allowed",
    ast.TryStar: "try statements are not allowed",
    ast.With: "with statements are not allowed",
    ast.AsyncWith: "with statements are not allowed",
    ast.Raise: "raise is not allowed",
    ast.Assert: "assert is not allowed",
    ast.Delete: "del is not allowed",
    ast.Match: "match statements are not allowed",
    ast.AugAssign: "augmented assignment is not allowed",
    ast.AnnAssign: "annotated assignment is not allowed",
    ast.NamedExpr: "assignment expressions (:=) are not allowed",
    ast.JoinedStr: "f-strings are not allowed",
    ast.Subscript: "subscripts are not allowed",
    ast.Starred: "starred arguments are not allowed",
    ast.BinOp: "arithmetic is not allowed",
    ast.Yield: "yield is not allowed",
    ast.YieldFrom: "yield is not allowed",
    ast.Await: "await is not allowed",
    ast.List: "list displays are not allowed",
    ast.Tuple: "tuple displays are not allowed (except `up=` of check_on_top_of)",
    ast.Set: "set displays are not allowed",
    ast.Dict: "dict displays are not allowed",
    ast.Slice: "slices are not allowed",
}
_COMPARE_OPS = (ast.Eq, ast.NotEq, ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Is, ast.IsNot)
_UNARY_OPS = (ast.Not, ast.USub, ast.UAdd)
_DEF_LINE = re.compile(r"^\s*(?:async\s+def\s|def\s|@)")
_BARE_SIGNATURE = re.compile(r"^\s*[A-Za-z_]\w*\s*\(")  # a completion of a prompt that ended in "def"


def _refuse(node: ast.AST | None, reason: str) -> UnsafeSuccessCode:
    line = getattr(node, "lineno", None)
    return UnsafeSuccessCode(f"line {line}: {reason}" if line else reason)


def _parses(text: str) -> ast.Module | None:
    try:
        return ast.parse(text)
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return None


def extract_function(text: str) -> str:
    """The function's source from an LLM reply: fences and prose dropped, Python around it kept."""
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    fenced = re.findall(r"```[^\n]*\n(.*?)(?:```|$)", text, flags=re.S)
    if fenced:
        text = next((block for block in fenced if any(map(_DEF_LINE.match, block.split("\n")))), fenced[0])
    lines = text.split("\n")
    start = next((i for i, line in enumerate(lines) if _DEF_LINE.match(line)), None)
    if start is None:
        start = next((i for i, line in enumerate(lines) if line.strip()), 0)
        if not _BARE_SIGNATURE.match(lines[start]):
            return textwrap.dedent(text).strip("\n")
        lines[start] = "def " + lines[start].lstrip()
    end = len(lines)
    while end > start + 1 and _parses(textwrap.dedent("\n".join(lines[start:end]))) is None:
        end -= 1
    head, tail = "\n".join(lines[:start]), "\n".join(lines[end:])
    keep = [part for part in (head, tail) if (tree := _parses(textwrap.dedent(part))) and tree.body]
    body = textwrap.dedent("\n".join(lines[start:end]))
    if head in keep:
        body = textwrap.dedent(head) + "\n" + body
    if tail in keep:
        body = body + "\n" + textwrap.dedent(tail)
    return body.strip("\n")


class _Checker:
    """Walks the function's AST; every node type must be handled explicitly or it is refused."""

    def __init__(self, names: Iterable[str]):
        self.scene = {_key(n) for n in names}
        self.locals: set[str] = set()
        self.nodes = 0

    def function(self, tree: ast.Module) -> ast.FunctionDef:
        if len(tree.body) != 1 or not isinstance(tree.body[0], ast.FunctionDef):
            extra = next((s for s in tree.body if not isinstance(s, ast.FunctionDef)), None)
            if isinstance(extra, ast.AsyncFunctionDef):
                raise _refuse(extra, "async functions are not allowed")
            what = f"; found {type(extra).__name__}" if extra is not None else ""
            raise _refuse(extra, f"the code must be exactly one function definition{what}")
        fn = tree.body[0]
        if fn.decorator_list:
            raise _refuse(fn, "decorators are not allowed")
        if getattr(fn, "type_params", None):
            raise _refuse(fn, "type parameters are not allowed")
        self._arguments(fn)
        if fn.returns is not None and not (isinstance(fn.returns, ast.Name) and fn.returns.id == "bool"):
            raise _refuse(fn, "the return annotation may only be `bool`")
        fn.returns = None
        self.locals = {
            t.id
            for node in ast.walk(fn)
            if isinstance(node, ast.Assign)
            for t in node.targets
            if isinstance(t, ast.Name)
        }
        body = fn.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            if not isinstance(body[0].value.value, str):
                raise _refuse(body[0], "expression statements are not allowed")
            body = body[1:]  # the docstring
        self._block(body, depth=1)
        return fn

    def _arguments(self, fn: ast.FunctionDef) -> None:
        a = fn.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.posonlyargs:
            raise _refuse(fn, f"the parameters must be exactly ({', '.join(PARAMETERS)})")
        if a.defaults or a.kw_defaults:
            raise _refuse(fn, "default arguments are not allowed")
        if tuple(arg.arg for arg in a.args) != PARAMETERS:
            raise _refuse(fn, f"the parameters must be exactly ({', '.join(PARAMETERS)})")
        for arg in a.args:
            if arg.annotation is not None and not (
                isinstance(arg.annotation, ast.Name) and arg.annotation.id == "EnvState"
            ):
                raise _refuse(fn, "parameter annotations may only be `EnvState`")
            arg.annotation = None

    def _count(self, node: ast.AST, depth: int) -> None:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise _refuse(node, f"the function is too long (more than {MAX_NODES} syntax nodes)")
        if depth > MAX_DEPTH:
            raise _refuse(node, f"the code is nested too deeply (more than {MAX_DEPTH} levels)")

    def _block(self, body: list[ast.stmt], depth: int) -> None:
        for stmt in body:
            self._stmt(stmt, depth)

    def _stmt(self, node: ast.stmt, depth: int) -> None:
        self._count(node, depth)
        match node:
            case ast.Return(value=None):
                raise _refuse(node, "`return` needs a value")
            case ast.Return(value=value):
                self._expr(value, depth + 1)
            case ast.If():
                self._expr(node.test, depth + 1)
                self._block(node.body, depth + 1)
                self._block(node.orelse, depth + 1)
            case ast.Assign():
                for target in node.targets:
                    if not isinstance(target, ast.Name):
                        raise _refuse(node, "only simple names can be assigned")
                    self._name_ok(target, target.id)
                    if target.id in PARAMETERS or target.id in STATE_API:
                        raise _refuse(node, f"`{target.id}` cannot be reassigned")
                self._expr(node.value, depth + 1)
            case ast.Pass():
                pass
            case ast.Expr():
                raise _refuse(node, "expression statements are not allowed (they have no effect)")
            case _:
                raise _refuse(
                    node, _REFUSED.get(type(node), f"{type(node).__name__} statements are not allowed")
                )

    def _name_ok(self, node: ast.AST, name: str) -> None:
        if name.startswith("_"):
            raise _refuse(node, f"names starting with '_' are not allowed (`{name}`)")

    def _expr(self, node: ast.expr, depth: int) -> None:
        self._count(node, depth)
        match node:
            case ast.BoolOp():
                for value in node.values:
                    self._expr(value, depth + 1)
            case ast.UnaryOp():
                if not isinstance(node.op, _UNARY_OPS):
                    raise _refuse(node, "only the unary operators not, - and + are allowed")
                self._expr(node.operand, depth + 1)
            case ast.Compare():
                if not all(isinstance(op, _COMPARE_OPS) for op in node.ops):
                    raise _refuse(node, "only == != < <= > >= is and is not comparisons are allowed")
                for value in (node.left, *node.comparators):
                    self._expr(value, depth + 1)
            case ast.IfExp():
                for value in (node.test, node.body, node.orelse):
                    self._expr(value, depth + 1)
            case ast.Constant():
                self._constant(node)
            case ast.Name():
                self._name_ok(node, node.id)
                if node.id in STATE_API:
                    raise _refuse(node, f"`{node.id}` can only be called")
                if node.id not in PARAMETERS and node.id not in self.locals:
                    raise _refuse(
                        node,
                        f"name `{node.id}` is not defined here (allowed: the parameters, "
                        f"local variables and {', '.join(STATE_API)})",
                    )
            case ast.Attribute():
                self._attribute(node)
            case ast.Call():
                self._call(node, depth)
            case _:
                raise _refuse(node, _REFUSED.get(type(node), f"{type(node).__name__} is not allowed"))

    def _constant(self, node: ast.Constant) -> None:
        value = node.value
        if value is None or isinstance(value, bool):
            return
        if isinstance(value, int | float):
            if not _bounded(value):
                raise _refuse(node, f"numbers must be finite and at most {MAX_NUMBER:g} in size")
            return
        if isinstance(value, str):
            raise _refuse(node, "string constants are only allowed as scene names in state-API calls")
        raise _refuse(node, f"{type(value).__name__} constants are not allowed")

    def _attribute(self, node: ast.Attribute) -> None:
        self._name_ok(node, node.attr)
        if not (isinstance(node.value, ast.Name) and node.value.id in PARAMETERS):
            raise _refuse(node, "attributes can only be read from init_state or final_state")
        if node.attr not in STATE_ATTRIBUTES:
            raise _refuse(
                node, f"attribute `{node.attr}` is not allowed (allowed: {', '.join(STATE_ATTRIBUTES)})"
            )
        node.attr = STATE_ATTRIBUTES[node.attr]

    def _call(self, node: ast.Call, depth: int) -> None:
        func = node.func
        if isinstance(func, ast.Attribute):
            self._name_ok(func, func.attr)
            raise _refuse(node, "method calls are not allowed")
        if not isinstance(func, ast.Name):
            raise _refuse(node, "only state-API functions can be called")
        self._name_ok(func, func.id)
        if func.id not in STATE_API:
            raise _refuse(node, f"function `{func.id}` is not allowed (allowed: {', '.join(STATE_API)})")
        signature = STATE_API[func.id][1]
        if any(isinstance(a, ast.Starred) for a in node.args) or any(k.arg is None for k in node.keywords):
            raise _refuse(node, "starred arguments are not allowed")
        state, *names = node.args or [None]
        if not (isinstance(state, ast.Name) and state.id in PARAMETERS):
            raise _refuse(node, f"the first argument of {func.id} must be init_state or final_state")
        if len(names) != signature.names:
            raise _refuse(
                node,
                f"{func.id} takes the state and {signature.names} name(s) as positional "
                f"arguments, got {len(names)}",
            )
        for position, arg in enumerate(names):
            self._scene_name(node, func.id, arg, special=position in signature.special)
        if all(_key(arg.value) in _SPECIAL for arg in names):
            raise _refuse(node, f"{func.id} needs at least one name from the scene")
        for keyword in node.keywords:
            self._keyword(node, func.id, signature, keyword)

    def _scene_name(self, call: ast.Call, func: str, arg: ast.expr, *, special: bool) -> None:
        if not (isinstance(arg, ast.Constant) and isinstance(arg.value, str)):
            raise _refuse(call, f"the names passed to {func} must be string constants")
        if len(arg.value) > MAX_STRING:
            raise _refuse(call, f"names are at most {MAX_STRING} characters")
        key = _key(arg.value)
        if key not in self.scene and not (special and key in _SPECIAL):
            raise _refuse(call, f"{arg.value!r} is not in the scene")

    def _keyword(self, call: ast.Call, func: str, signature: _Signature, keyword: ast.keyword) -> None:
        kind = signature.keywords.get(keyword.arg)
        if kind is None:
            allowed = ", ".join(signature.keywords) or "none"
            raise _refuse(call, f"keyword `{keyword.arg}` is not allowed for {func} (allowed: {allowed})")
        if kind == "vector":
            value = keyword.value
            if not (isinstance(value, ast.Tuple | ast.List) and len(value.elts) == 3):
                raise _refuse(call, "`up` must be three numbers, e.g. up=(0, 0, 1)")
            for element in value.elts:
                _number(call, element, (-MAX_NUMBER, MAX_NUMBER))
            keyword.value = ast.Tuple(elts=value.elts, ctx=ast.Load())
        else:
            _number(call, keyword.value, kind)


def _bounded(value: int | float) -> bool:
    """Finite and at most MAX_NUMBER in size; ints compare exactly, however many digits they have."""
    return (
        abs(value) <= MAX_NUMBER
        if isinstance(value, int)
        else math.isfinite(value) and abs(value) <= MAX_NUMBER
    )


def _number(call: ast.Call, node: ast.expr, bounds: tuple[float, float]) -> float:
    sign = 1.0
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        sign, node = (-1.0 if isinstance(node.op, ast.USub) else 1.0), node.operand
    value = node.value if isinstance(node, ast.Constant) else None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _refuse(call, "keyword values must be number constants")
    if not _bounded(value):
        raise _refuse(call, f"numbers must be finite and at most {MAX_NUMBER:g} in size")
    if not bounds[0] <= sign * value <= bounds[1]:
        raise _refuse(call, f"{sign * value:g} is outside [{bounds[0]:g}, {bounds[1]:g}]")
    return sign * value


class _Budget:
    def __init__(self, deadline: float):
        self.deadline, self.calls = deadline, 0

    def wrap(self, fn: Callable[..., bool]) -> Callable[..., bool]:
        def guarded(*args, **kwargs) -> bool:
            self.calls += 1
            if self.calls > MAX_CALLS:
                raise SuccessCheckError(f"success check made more than {MAX_CALLS} state-API calls")
            if time.monotonic() > self.deadline:
                raise SuccessCheckError("success check ran past its time limit")
            return fn(*args, **kwargs)

        return guarded


class SuccessCheck:
    """A compiled success check: `check(init_state, final_state) -> bool`; `source` is the code it runs."""

    def __init__(self, name: str, source: str, code: types.CodeType, time_limit_s: float):
        self.name, self.source, self._code, self._time_limit_s = name, source, code, time_limit_s

    def __repr__(self) -> str:
        return f"SuccessCheck({self.name!r})"

    def __call__(self, init_state: EnvState, final_state: EnvState) -> bool:
        for name, state in zip(PARAMETERS, (init_state, final_state), strict=True):
            if not isinstance(state, EnvState):
                raise TypeError(f"{name} must be an EnvState, not {type(state).__name__}")
        budget = _Budget(time.monotonic() + self._time_limit_s)
        scope = {"__builtins__": {}} | {name: budget.wrap(fn) for name, (fn, _) in STATE_API.items()}
        try:
            result = types.FunctionType(self._code, scope)(init_state, final_state)
        except SuccessCheckError:
            raise
        except Exception as error:  # the LLM's code failed at run time (e.g. an unset local)
            raise SuccessCheckError(f"success check raised {type(error).__name__}: {error}") from None
        if isinstance(result, np.bool_):
            result = bool(result)
        if not isinstance(result, bool):
            raise SuccessCheckError(f"success check returned {type(result).__name__}, not a bool")
        return result


def compile_success_check(code: str, names: Iterable[str], *, time_limit_s: float = 1.0) -> SuccessCheck:
    """A callable `(init_state, final_state) -> bool` running `code`; `UnsafeSuccessCode` if refused.

    `names` are the scene's object and part names (`EnvState.names()`); string arguments must be among
    them. The callable raises `SuccessCheckError` when the code errs, returns a non-bool, or exceeds
    `MAX_CALLS` predicate calls or `time_limit_s`.
    """
    if not isinstance(code, str):
        raise UnsafeSuccessCode(f"the code must be a string, not {type(code).__name__}")
    if len(code) > MAX_CODE_CHARS:
        raise UnsafeSuccessCode(f"the code is too long ({len(code)} > {MAX_CODE_CHARS} characters)")
    if code.count("\n") >= MAX_CODE_LINES:
        raise UnsafeSuccessCode(f"the code is too long (more than {MAX_CODE_LINES} lines)")
    if not time_limit_s > 0:
        raise ValueError(f"time_limit_s must be positive, got {time_limit_s}")
    scene = [] if isinstance(names, str) else list(names)
    if not scene or not all(isinstance(n, str) for n in scene):
        raise TypeError(f"names must be a non-empty list of the scene's object and part names, got {names!r}")
    source = extract_function(code)
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError) as error:
        raise UnsafeSuccessCode(f"not valid Python: {error}") from None
    except (RecursionError, MemoryError):
        raise UnsafeSuccessCode("the code is nested too deeply to parse") from None
    fn = _Checker(scene).function(tree)
    module = ast.fix_missing_locations(ast.Module(body=[fn], type_ignores=[]))
    compiled = compile(module, "<success check>", "exec")
    function_code = next(c for c in compiled.co_consts if isinstance(c, types.CodeType))
    return SuccessCheck(fn.name, source, function_code, time_limit_s)
