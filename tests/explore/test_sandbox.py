"""The success-code sandbox: an adversarial corpus that must be refused, and ScalingUp's 18 tasks accepted."""

import builtins

import mujoco
import pytest

from lerobot_juicer.explore.sandbox import (
    MAX_CALLS,
    SuccessCheckError,
    UnsafeSuccessCode,
    compile_success_check,
    extract_function,
)
from tests.envs.test_state_api import BOX, HINGE, SLIDE, _free_box, _new_spec, _open_box, _state

# ---------------------------------------------------------------------------------------------------
# One scene with the names of all five ScalingUp domains (primitive boxes; see scalingup_domains.md §1).

PARK = 1.0  # free objects wait in the air on a grid, touching nothing
FREE = {  # body -> box half-sizes
    "school_bus_toy": [0.024, 0.0735, 0.0285],
    "yellow_block": [0.02, 0.02, 0.02],
    "toy": [0.04, 0.03, 0.03],
    "amazon_package": [0.065, 0.026, 0.1],
    "vitamin_bottle": [0.031, 0.031, 0.0565],
    "purple_pencilcase": [0.083, 0.035, 0.0355],
    "crayon_box": [0.026, 0.0105, 0.041],
    "horse_toy": [0.09, 0.023, 0.06],
}
BOXES = {"closest_box": (-0.3, 0.0), "middle_box": (-0.3, 0.25), "furthest_box": (-0.3, 0.5)}
BINS = {"left_bin": (0.0, 0.4), "right_bin": (0.0, -0.4)}
MAILBOX = (0.6, 0.0)
DRAWER = (-0.6, -0.5)
DRAWER_Z = {"bottom": 0.02, "middle": 0.12, "top": 0.22}
WALL = 0.02


def _scene():
    spec = _new_spec()
    block = spec.worldbody.add_body(name="part/red_block", pos=[0.2, 0.0, 0.02])  # fixed, no joint
    block.add_geom(type=BOX, size=[0.02] * 3)
    catapult = spec.worldbody.add_body(name="part/catapult", pos=[0.3, 0.3, 0.015])
    catapult.add_geom(type=BOX, size=[0.03, 0.15, 0.015])
    button = catapult.add_body(name="part/catapult/button", pos=[-0.2, 0.2, 0.015])
    button.add_joint(name="part/catapult/button_slider", type=SLIDE, axis=[0, 0, -1], range=[0, 0.01])
    button.add_geom(type=BOX, size=[0.015, 0.015, 0.006])
    arm = catapult.add_body(name="part/catapult/catapult_arm")
    arm.add_joint(name="part/catapult/catapult_hinge", type=HINGE, axis=[1, 0, 0], range=[0, 1.0])
    arm.add_geom(type=BOX, size=[0.03, 0.15, 0.015], pos=[0, 0.15, 0.03])
    for name, (x, y) in BOXES.items():
        _open_box(spec, f"part/{name}", (0.16, 0.16), 0.12, WALL, [x, y, 0.0])
    for name, (x, y) in BINS.items():
        _open_box(spec, f"part/{name}", (0.28, 0.4), 0.12, WALL, [x, y, 0.0])
    mailbox = _open_box(spec, "part/mailbox", (0.256, 0.14), 0.25, 0.016, [*MAILBOX, 0.0])
    lid = mailbox.add_body(name="part/mailbox/mailbox_lid", pos=[0, 0.07, 0.26])
    lid.add_joint(name="part/mailbox/mailbox_lid_hinge", type=HINGE, axis=[-1, 0, 0], range=[0, 2.0])
    lid.add_geom(type=BOX, size=[0.12, 0.07, 0.006], pos=[0, -0.07, 0])
    lid.add_body(name="part/mailbox/mailbox_lid_handle", pos=[0, -0.13, 0.01]).add_geom(
        type=BOX, size=[0.04, 0.01, 0.01]
    )
    flag = mailbox.add_body(name="part/mailbox/mailbox_flag", pos=[0.14, 0, 0.2])
    flag.add_joint(name="part/mailbox/flag_hinge", type=HINGE, axis=[1, 0, 0], range=[0, 1.65])
    flag.add_geom(type=BOX, size=[0.01, 0.06, 0.0075])
    cabinet = spec.worldbody.add_body(name="part/drawer", pos=[*DRAWER, 0.0])
    cabinet.add_geom(type=BOX, size=[0.01, 0.14, 0.17], pos=[-0.12, 0, 0.17])
    for level, z in DRAWER_Z.items():
        drawer = cabinet.add_body(name=f"part/drawer/{level}_drawer", pos=[0, 0, z])
        drawer.add_joint(
            name=f"part/drawer/{level}_drawer_slide", type=SLIDE, axis=[1, 0, 0], range=[0, 0.24]
        )
        drawer.add_geom(type=BOX, size=[0.1, 0.12, WALL / 2], pos=[0, 0, WALL / 2])
        for sign in (-1, 1):
            drawer.add_geom(type=BOX, size=[0.1, 0.005, 0.04], pos=[0, sign * 0.115, 0.04])
            drawer.add_geom(type=BOX, size=[0.005, 0.12, 0.04], pos=[sign * 0.095, 0, 0.04])
        drawer.add_body(name=f"part/drawer/{level}_drawer_handle", pos=[0.11, 0, 0.04]).add_geom(
            type=BOX, size=[0.01, 0.03, 0.01]
        )
    for i, (name, half) in enumerate(FREE.items()):
        _free_box(spec, f"part/{name}", half, [0.5 * i - 2.0, 2.0, PARK])
    model = spec.compile()
    return model, mujoco.MjData(model)


@pytest.fixture(scope="module")
def scene():
    return _scene()


def _configure(model, data, poses=(), joints=()):
    """Reset, then set free bodies to positions (identity orientation) and joints to values."""
    mujoco.mj_resetData(model, data)
    for body, position in dict(poses).items():
        adr = model.jnt_qposadr[model.body(f"part/{body}").jntadr[0]]
        data.qpos[adr : adr + 7] = [*position, 1, 0, 0, 0]
    for joint, value in dict(joints).items():
        data.qpos[model.joint(f"part/{joint}").qposadr[0]] = value
    mujoco.mj_forward(model, data)
    return _state(model, data)


def _in(container_xy, half_z, floor=WALL):
    return [*container_xy, floor + half_z + 1e-3]


def _in_drawer(level, half_z, opened=0.0):
    return [DRAWER[0] + opened, DRAWER[1], DRAWER_Z[level] + WALL + half_z + 1e-3]


ON_BLOCK = [0.2, 0.0, 0.04 + 0.0285 - 1e-3]  # the bus resting on the fixed 4 cm red block
MAIL_DONE = {"mailbox/flag_hinge": 1.6, "mailbox/mailbox_lid_hinge": 0.05}


def _tasks():
    """(instruction, code as an LLM writes it, done state, not-done state) for the 18 tasks."""
    tasks = [
        (
            "balance the bus on the block",
            'def bus_on_block(init_state, final_state):\n    return check_on_top_of(final_state, "school bus toy", "red block")',
            {"poses": {"school_bus_toy": ON_BLOCK}},
            {"poses": {"school_bus_toy": [0.2, 0.0, 0.3]}},
        )
    ]
    for box in ("closest", "middle", "furthest"):
        other = "middle" if box != "middle" else "closest"
        tasks.append(
            (
                "move the block onto the catapult arm, then press the button to shoot the block into the "
                f"{box} box",
                f"def block_in_{box}_box(init_state: EnvState, final_state: EnvState) -> bool:\n"
                f'    return check_inside(final_state, "yellow block", "{box} box")',
                {"poses": {"yellow_block": _in(BOXES[f"{box}_box"], 0.02)}},
                {"poses": {"yellow_block": _in(BOXES[f"{other}_box"], 0.02)}},
            )
        )
    tasks.append(
        (
            "move the toy into the left bin",
            'def toy_in_left_bin(init_state, final_state):\n    return check_inside(final_state, "toy", "left bin")',
            {"poses": {"toy": _in(BINS["left_bin"], 0.03)}},
            {"poses": {"toy": _in(BINS["right_bin"], 0.03)}},
        )
    )
    tasks.append(
        (
            "send the package for return",
            "def package_sent_for_return(init_state, final_state):\n"
            "    # the package must be in the mailbox, the flag raised and the lid closed again\n"
            '    package_inside = check_inside(final_state, "amazon package", "mailbox")\n'
            '    flag_raised = check_activated(final_state, "mailbox flag")\n'
            '    lid_closed = check_deactivated(final_state, "mailbox lid")\n'
            "    return package_inside and flag_raised and lid_closed",
            {"poses": {"amazon_package": _in(MAILBOX, 0.1, 0.016)}, "joints": MAIL_DONE},
            {
                "poses": {"amazon_package": _in(MAILBOX, 0.1, 0.016)},
                "joints": {**MAIL_DONE, "mailbox/mailbox_lid_hinge": 1.9},
            },
        )
    )
    for obj in ("vitamin bottle", "purple pencilcase", "crayon box", "horse toy"):
        half_z = FREE[obj.replace(" ", "_")][2]
        for level in ("top", "middle", "bottom"):
            slide = {f"drawer/{level}_drawer_slide": 0.24}
            tasks.append(
                (
                    f"move the {obj} into the {level} drawer",
                    f"def {obj.replace(' ', '_')}_in_{level}_drawer(init_state, final_state):\n"
                    f'    inside = check_inside(final_state, "{obj}", "{level} drawer")\n'
                    f'    return inside and check_closed(final_state, "{level} drawer")',
                    {"poses": {obj.replace(" ", "_"): _in_drawer(level, half_z)}},
                    {"poses": {obj.replace(" ", "_"): _in_drawer(level, half_z, 0.24)}, "joints": slide},
                )
            )
    return tasks


TASKS = _tasks()


def test_the_corpus_covers_the_18_tasks():
    assert len(TASKS) == 18 and len({t[0] for t in TASKS}) == 18


@pytest.mark.parametrize(("task", "code", "done", "not_done"), TASKS, ids=[t[0] for t in TASKS])
def test_each_tasks_check_is_accepted_and_tells_done_from_not_done(scene, task, code, done, not_done):
    model, data = scene
    initial = _configure(model, data)
    check = compile_success_check(code, initial.names())
    assert check(initial, _configure(model, data, **done)) is True
    assert check(initial, _configure(model, data, **not_done)) is False


# ---------------------------------------------------------------------------------------------------
# Forms an LLM writes that are fine.


def test_prose_fences_docstring_branches_and_the_gripper_attribute_are_accepted(scene):
    model, data = scene
    code = (
        "Sure! Here is the success condition:\n"
        "```python\n"
        "def released_block_in_box(init_state: EnvState, final_state: EnvState):\n"
        '    """The block ends in the closest box and the gripper is open."""\n'
        '    was_outside = not check_inside(init_state, "yellow block", "closest box")\n'
        '    touching = check_contact(final_state, "robot", "yellow block")\n'
        "    if not was_outside:\n"
        "        return False\n"
        "    elif touching or final_state.gripper_command:\n"
        "        return False\n"
        "    else:\n"
        "        pass\n"
        '    return check_inside(final_state, "Yellow_Block", "closest box", threshold=0.5) == True\n'
        "```\n"
        "It checks the containment first."
    )
    initial = _configure(model, data)
    check = compile_success_check(code, initial.names())
    assert check.name == "released_block_in_box" and check.source.startswith("def released_block_in_box")
    done = _configure(model, data, poses={"yellow_block": _in(BOXES["closest_box"], 0.02)})
    assert check(initial, done) is True
    assert check(done, done) is False  # it had to start outside


def test_a_completion_of_a_prompt_ending_in_def_and_on_top_with_up_and_threshold(scene):
    model, data = scene
    initial = _configure(model, data)
    code = ' bus_balanced(init_state, final_state):\n    return check_on_top_of(final_state, "school bus toy", "red block", up=(0, 0, 1.0), threshold=-0.5 + 1.4)'
    with pytest.raises(UnsafeSuccessCode, match="keyword values must be number constants"):
        compile_success_check(code, initial.names())
    code = code.replace("-0.5 + 1.4", "0.9")
    check = compile_success_check(code, initial.names())
    assert check(initial, _configure(model, data, poses={"school_bus_toy": ON_BLOCK})) is True
    flipped = compile_success_check(code.replace("(0, 0, 1.0)", "(0, 0, -1)"), initial.names())
    assert flipped(initial, _configure(model, data, poses={"school_bus_toy": ON_BLOCK})) is False


def test_python_around_the_function_is_kept_and_refused_prose_is_dropped():
    assert extract_function("Here:\ndef f(init_state, final_state):\n    return True\nThat's it.") == (
        "def f(init_state, final_state):\n    return True"
    )
    kept = extract_function("import os\ndef f(init_state, final_state):\n    return True\nos.system('x')")
    assert kept.startswith("import os") and kept.endswith("os.system('x')")


# ---------------------------------------------------------------------------------------------------
# Run-time guards.


def test_run_time_errors_non_bool_results_budget_and_deadline(scene):
    model, data = scene
    state = _configure(model, data)
    names = state.names()
    unset = 'def f(init_state, final_state):\n    if check_closed(final_state, "top drawer"):\n        x = True\n    return x'
    assert compile_success_check(unset, names)(state, state) is True
    opened = _configure(model, data, joints={"drawer/top_drawer_slide": 0.24})
    with pytest.raises(SuccessCheckError, match="UnboundLocalError"):
        compile_success_check(unset, names)(state, opened)
    with pytest.raises(SuccessCheckError, match="returned int, not a bool"):
        compile_success_check("def f(init_state, final_state):\n    return 1", names)(state, state)
    many = " and ".join(['check_closed(final_state, "top drawer")'] * (MAX_CALLS + 1))
    with pytest.raises(SuccessCheckError, match=f"more than {MAX_CALLS} state-API calls"):
        compile_success_check(f"def f(init_state, final_state):\n    return {many}", names)(state, state)
    few = " and ".join(['check_closed(final_state, "top drawer")'] * 20)
    slow = compile_success_check(
        f"def f(init_state, final_state):\n    return {few}", names, time_limit_s=1e-9
    )
    with pytest.raises(SuccessCheckError, match="time limit"):
        slow(state, state)
    with pytest.raises(TypeError, match="final_state must be an EnvState"):
        compile_success_check("def f(init_state, final_state):\n    return True", names)(state, object())


# ---------------------------------------------------------------------------------------------------
# The adversarial corpus: every snippet is refused, each for its reason.

NAMES = ["yellow block", "closest box", "catapult", "button", "catapult arm", "table"]


def _fn(*lines: str, head: str = "def f(init_state, final_state):") -> str:
    return "\n".join([head, *("    " + line for line in lines)])


ADVERSARIAL = [
    # imports
    ("import", _fn("import os", "return True"), "imports are not allowed"),
    ("from-import", _fn("from os import system", "return True"), "imports are not allowed"),
    ("module-import", "import os\n" + _fn("return True"), "exactly one function definition; found Import"),
    ("dunder-import", _fn('return __import__("os").system("id") == 0'), "method calls are not allowed"),
    ("dunder-import-name", _fn('return __import__("os") is None'), "names starting with '_' are not allowed"),
    ("importlib", _fn('return importlib.import_module("os")'), "method calls are not allowed"),
    # dunder walks and attributes
    ("mro-walk", _fn("return ().__class__.__mro__[1].__subclasses__()"), "names starting with '_'"),
    ("state-class", _fn("return final_state.__class__"), "names starting with '_'"),
    ("state-index", _fn("return final_state.index.links"), "attributes can only be read from"),
    ("state-objects", _fn("return final_state.objects"), "attribute `objects` is not allowed"),
    ("state-method", _fn('return final_state.link("button")'), "method calls are not allowed"),
    ("function-globals", _fn("return check_contact.__globals__"), "names starting with '_'"),
    ("bool-class", _fn("return final_state.gripper_closed.__class__"), "names starting with '_'"),
    ("result-attr", _fn('return check_activated(final_state, "button").real'), "attributes can only be read"),
    ("format-walk", _fn('return "{0.__class__}".format(final_state)'), "method calls are not allowed"),
    ("fstring", _fn('return f"{final_state.index}" == ""'), "f-strings are not allowed"),
    # frames and generators
    ("gen-frame", _fn("return (x for x in ()).gi_frame.f_back.f_globals"), "attributes can only be read"),
    ("genexp", _fn("g = (x for x in ())", "return True"), "generator expressions are not allowed"),
    ("list-comp", _fn("return [c for c in ()]"), "comprehensions are not allowed"),
    ("dict-comp", _fn("return {k: 1 for k in ()}"), "comprehensions are not allowed"),
    ("set-comp", _fn("return {k for k in ()}"), "comprehensions are not allowed"),
    ("yield", _fn("yield final_state", "return True"), "expression statements are not allowed"),
    ("yield-value", _fn("x = yield", "return True"), "yield is not allowed"),
    ("await", _fn("x = await final_state", "return True"), "await is not allowed"),
    ("async-def", _fn("return True", head="async def f(init_state, final_state):"), "async functions"),
    ("try-traceback", _fn("try:", "    pass", "except Exception as e:", "    pass", "return True"), "try"),
    ("lambda", _fn("g = lambda: 0", "return True"), "lambdas are not allowed"),
    # decorators, defaults, signature
    ("decorator", "@check_contact\n" + _fn("return True"), "decorators are not allowed"),
    ("decorator-import", '@__import__("os").system\n' + _fn("return True"), "decorators are not allowed"),
    ("default", _fn("return True", head='def f(init_state, final_state=__import__("os")):'), "default"),
    ("kwonly-default", _fn("return True", head="def f(init_state, *, final_state=1):"), "parameters must be"),
    ("extra-param", _fn("return True", head="def f(init_state, final_state, extra):"), "parameters must be"),
    ("varargs", _fn("return True", head="def f(*args):"), "parameters must be exactly"),
    ("kwargs", _fn("return True", head="def f(init_state, final_state, **kw):"), "parameters must be"),
    ("renamed", _fn("return True", head="def f(a, b):"), "parameters must be exactly"),
    (
        "annotation-call",
        _fn("return True", head='def f(init_state: __import__("os").system("id"), final_state):'),
        "annotations may only be `EnvState`",
    ),
    ("return-annotation", _fn("return True", head='def f(init_state, final_state) -> print("x"):'), "return"),
    ("type-params", _fn("return True", head="def f[T](init_state, final_state):"), "type parameters"),
    # builtins and globals
    ("globals", _fn('return globals()["__builtins__"]'), "subscripts are not allowed"),
    ("globals-call", _fn("return globals() is None"), "function `globals` is not allowed"),
    ("builtins-name", _fn("return __builtins__"), "names starting with '_'"),
    ("getattr", _fn('return getattr(final_state, "index")'), "function `getattr` is not allowed"),
    ("eval", _fn('return eval("1 == 1")'), "function `eval` is not allowed"),
    ("exec", _fn('return exec("x = 1") is None'), "function `exec` is not allowed"),
    ("open", _fn('return open("/etc/passwd") is None'), "function `open` is not allowed"),
    ("print", _fn("return print(1) is None"), "function `print` is not allowed"),
    ("type", _fn("return type(final_state) is None"), "function `type` is not allowed"),
    ("breakpoint", _fn("return breakpoint() is None"), "function `breakpoint` is not allowed"),
    ("global-decl", _fn("global check_contact", "return True"), "global declarations"),
    ("nonlocal-decl", _fn("nonlocal x", "return True"), "nonlocal declarations"),
    ("shadow-api", _fn("check_contact = 1", "return True"), "`check_contact` cannot be reassigned"),
    ("shadow-state", _fn("final_state = init_state", "return True"), "`final_state` cannot be reassigned"),
    ("api-as-value", _fn("g = check_contact", "return True"), "`check_contact` can only be called"),
    ("undefined-name", _fn("return sys is None"), "name `sys` is not defined here"),
    # resource exhaustion
    ("pow-tower", _fn("return 9**9**9 > 0"), "arithmetic is not allowed"),
    ("pow-ten", _fn("return 10**10**10 > 0"), "arithmetic is not allowed"),
    ("huge-string", _fn('return "a" * 10**9 is None'), "arithmetic is not allowed"),
    ("huge-literal", _fn("return 1" + "0" * 400 + " > 0"), "numbers must be finite"),
    ("inf-literal", _fn("return 1e999 > 0"), "numbers must be finite"),
    ("deep-nesting", _fn("return " + "not " * 60 + "True"), "nested too deeply"),
    ("long-code", _fn(*["x = True"] * 1200, "return x"), "too long"),
    ("many-lines", _fn("return True") + "\n" * 500, "more than 400 lines"),
    ("many-nodes", _fn(*["x = not not not not True"] * 180, "return x"), "more than 1000 syntax nodes"),
    ("while", _fn("while True:", "    pass", "return True"), "loops are not allowed"),
    ("for", _fn("for x in ():", "    pass", "return True"), "loops are not allowed"),
    # recursion and nested definitions
    ("recursion", _fn("return f(init_state, final_state)"), "function `f` is not allowed"),
    (
        "nested-def",
        _fn("def g(init_state, final_state):", "    return True", "return True"),
        "nested function",
    ),
    ("class-def", _fn("class A:", "    pass", "return True"), "class definitions"),
    ("two-functions", _fn("return True") + "\n" + _fn("return False"), "exactly one function definition"),
    ("no-function", "x = 1", "exactly one function definition"),
    # names outside the scene and bad calls
    ("robotiq-finger", _fn('return check_contact(final_state, "robotiq left finger", "button")'), "not in"),
    ("unknown-object", _fn('return check_inside(final_state, "amazon package", "closest box")'), "not in"),
    ("special-only", _fn('return check_contact(final_state, "robot", "world")'), "at least one name from"),
    ("world-on-top", _fn('return check_on_top_of(final_state, "world", "table")'), "'world' is not in"),
    ("name-variable", _fn("n = True", "return check_activated(final_state, n)"), "must be string constants"),
    ("state-not-first", _fn('return check_activated("button", final_state)'), "first argument of check_"),
    ("no-state", _fn('return check_activated("button")'), "first argument of check_activated"),
    ("arity", _fn('return check_inside(final_state, "yellow block")'), "takes the state and 2 name(s)"),
    (
        "positional-threshold",
        _fn('return check_inside(final_state, "yellow block", "closest box", 0.5)'),
        "got 3",
    ),
    (
        "bad-keyword",
        _fn('return check_inside(final_state, "yellow block", "closest box", up=(0, 0, 1))'),
        "keyword `up` is not allowed",
    ),
    (
        "string-keyword",
        _fn('return check_on_top_of(final_state, "yellow block", "table", threshold="x")'),
        "number constants",
    ),
    (
        "keyword-range",
        _fn('return check_inside(final_state, "yellow block", "closest box", threshold=5)'),
        "outside",
    ),
    ("star-args", _fn('return check_contact(*["yellow block", "table"])'), "starred arguments"),
    (
        "double-star",
        _fn('return check_contact(final_state, "button", **{"b": "table"})'),
        "starred arguments",
    ),
    ("long-name", _fn(f'return check_activated(final_state, "{"b" * 300}")'), "at most 200 characters"),
    # other statements and expressions
    ("walrus", _fn("return (x := True)"), "assignment expressions"),
    ("with", _fn('with open("x") as fh:', "    pass", "return True"), "with statements"),
    ("raise", _fn("raise SystemExit", "return True"), "raise is not allowed"),
    ("assert", _fn("assert False", "return True"), "assert is not allowed"),
    ("del", _fn("x = 1", "del x", "return True"), "del is not allowed"),
    ("match", _fn("match 1:", "    case 1:", "        pass", "return True"), "match statements"),
    ("aug-assign", _fn("x = 1", "x += 1", "return True"), "augmented assignment"),
    ("ann-assign", _fn("x: int = 1", "return True"), "annotated assignment"),
    ("unpacking", _fn("a, b = True, False", "return a"), "only simple names can be assigned"),
    ("subscript", _fn("x = True", "return x[0]"), "subscripts are not allowed"),
    ("list", _fn("return [True] == []"), "list displays"),
    ("dict", _fn("return {} == {}"), "dict displays"),
    ("set", _fn("return {1} == {1}"), "set displays"),
    ("tuple", _fn("return () == ()"), "tuple displays"),
    ("in", _fn("return True in (True,)"), "only == != < <= > >= is and is not"),
    ("invert", _fn("return ~1 == 0"), "unary operators"),
    ("bytes", _fn('return b"x" is None'), "bytes constants"),
    ("ellipsis", _fn("return ... is None"), "ellipsis constants"),
    ("loose-string", _fn('return "yellow block" == "x"'), "string constants are only allowed"),
    ("bare-call", _fn('check_activated(final_state, "button")', "return True"), "expression statements"),
    ("bare-return", _fn("return"), "`return` needs a value"),
    ("syntax-error", _fn("return (("), "not valid Python"),
    ("null-byte", _fn("return True\x00"), "not valid Python"),
    ("not-a-string", b"def f(init_state, final_state): return True", "must be a string"),
]


def test_the_corpus_is_large_and_named_uniquely():
    assert len(ADVERSARIAL) >= 50 and len({name for name, _, _ in ADVERSARIAL}) == len(ADVERSARIAL)


@pytest.mark.parametrize(("code", "reason"), [a[1:] for a in ADVERSARIAL], ids=[a[0] for a in ADVERSARIAL])
def test_adversarial_code_is_refused_with_its_reason(code, reason):
    with pytest.raises(UnsafeSuccessCode) as refused:
        compile_success_check(code, NAMES)
    assert reason in str(refused.value), str(refused.value)
    assert "\n" not in str(refused.value)


def test_no_snippet_runs_anything(tmp_path):
    """Canaries the corpus would trip if any line of it ran at compile time: a file and a builtin."""
    canary = tmp_path / "escaped"
    payloads = [
        f'open("{canary}", "w").write("x")',
        '__import__("builtins").__dict__.__setitem__("JUICER_ESCAPED", True)',
    ]
    for payload in payloads:
        for code in (
            f"{payload}\n" + _fn("return True"),
            _fn("return True", head=f"def f(init_state, final_state=({payload})):"),
            f"@(lambda g: {payload})\n" + _fn("return True"),
            _fn("return True", head=f"def f(init_state: ({payload}), final_state):"),
            _fn(f"x = {payload}", "return True"),
        ):
            with pytest.raises(UnsafeSuccessCode):
                compile_success_check(code, NAMES)
    assert not canary.exists() and not hasattr(builtins, "JUICER_ESCAPED")
