"""Every function that a kernel compiled with floating-point freedoms (``fastmath``) calls must
be inlined (``inline="always"``).

Numba compiles a jitted function that a kernel calls for the first time with the kernel's
fastmath flags, and then uses that compiled version for every caller, also for direct calls
(checked with numba 0.68: ``x + dt * v`` in a helper gave fused multiply-adds in 11 % of 10^5
cases after a first call from a ``fastmath={"contract"}`` caller, and none after a first direct
call). A helper shared by a fastmath kernel and plain code would then round differently
depending on which was compiled first, i.e. on the order of calls and on the state of the
on-disk cache. Inlined helpers are always lowered with the flags of the function they are
inlined into, so every caller knows the freedoms its code runs under."""
import ast

from helpers import jit_functions


def _called_names(node):
    names = set()
    for call in ast.walk(node):
        if isinstance(call, ast.Call):
            if isinstance(call.func, ast.Name):
                names.add(call.func.id)
            elif isinstance(call.func, ast.Attribute):
                names.add(call.func.attr)
    return names


def _inlined(decorator):
    return 'inline="always"' in decorator.replace("'", '"')


def test_fastmath_kernels_call_only_inlined_jit_functions():
    """Also through inlined helpers: their calls are compiled inside the kernel too."""
    functions = jit_functions()
    kernels = [(name, entry) for name, entries in functions.items() for entry in entries
               if "fastmath" in entry[1]]
    assert len(kernels) >= 5, "the scan no longer finds the contact kernels"
    offenders = []
    for name, (path, _, node) in kernels:
        seen = {name}
        reach = [node]
        while reach:
            for called in sorted(_called_names(reach.pop()) - seen):
                seen.add(called)
                for callee_path, decorator, callee in functions.get(called, []):
                    if _inlined(decorator):
                        reach.append(callee)
                    else:
                        offenders.append(f"{path.name}:{name} calls {callee_path.name}:"
                                         f"{called} ({decorator})")
    assert not offenders, ("functions called from fastmath kernels must be inline='always' "
                           "(see this module's docstring):\n" + "\n".join(offenders))
