"""Schedule strings as DrQ-v2 writes them: ``0.2``, ``linear(1.0,0.1,100000)``,
``step_linear(init,final1,dur1,final2,dur2)``. The argument is the agent step, not the frame."""

import re
from functools import lru_cache

from srl.errors import UserError

_NUMBER = r"\s*([-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)\s*"
_LINEAR = re.compile(rf"^linear\({_NUMBER},{_NUMBER},{_NUMBER}\)$")
_STEP_LINEAR = re.compile(rf"^step_linear\({_NUMBER},{_NUMBER},{_NUMBER},{_NUMBER},{_NUMBER}\)$")


@lru_cache(maxsize=64)
def parse_schedule(spec):
    """Return a function ``step -> value`` for a schedule string; raise UserError if it does not parse."""
    text = str(spec).strip()
    try:
        constant = float(text)
    except ValueError:
        pass
    else:
        return lambda step: constant
    if match := _LINEAR.match(text):
        init, final, duration = map(float, match.groups())
        _require_positive(duration, spec)
        return lambda step: _lerp(init, final, step / duration)
    if match := _STEP_LINEAR.match(text):
        init, final1, duration1, final2, duration2 = map(float, match.groups())
        _require_positive(duration1, spec)
        _require_positive(duration2, spec)

        def step_linear(step):
            if step <= duration1:
                return _lerp(init, final1, step / duration1)
            return _lerp(final1, final2, (step - duration1) / duration2)

        return step_linear
    raise UserError(
        f"schedule {spec!r} does not parse: write a number, 'linear(init,final,duration)' "
        "or 'step_linear(init,final1,duration1,final2,duration2)'"
    )


def schedule(spec, step):
    return parse_schedule(spec)(step)


def _lerp(start, end, fraction):
    fraction = min(max(fraction, 0.0), 1.0)
    return (1.0 - fraction) * start + fraction * end


def _require_positive(duration, spec):
    if duration <= 0:
        raise UserError(f"schedule {spec!r} has a non-positive duration: durations are agent steps and must be > 0")
