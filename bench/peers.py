"""Translators from rvspec IR to two peer monitoring tools, for differential
tests (tests/check/test_peers.py) and the throughput benchmark (bench/throughput.py).

- reelay (PyPI ``reelay``): its Rye syntax for the discrete-timed monitor,
  ``reelay.discrete_timed_monitor(pattern=...)``; a step is a dict with a
  ``time`` field, the verdict ``update(step)["value"]``.
- rtamt (PyPI ``rtamt``): discrete-time past STL,
  ``rtamt.StlDiscreteTimeOnlineSpecification``; signals are floats, the
  verdict is the sign of the robustness ``update(t, [(name, value), ...])``.

The common fragment (what the translators accept; anything else raises
``Unsupported``): Boolean signals, comparisons of one numeric signal with a
constant, not/and/or/implies/iff, and the past operators with intervals that
count steps. Predicates and time units are rvspec's own. The semantic
differences found (and why each restriction exists) are in tests/check/test_peers.py.
"""

from __future__ import annotations

from rvspec.lang import ir


class Unsupported(ValueError):
    """The formula is outside the fragment the peer tool shares with rvspec."""


_FLIP = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}


def _signal_vs_constant(node: ir.Compare) -> tuple[str, str, float]:
    """``x op c`` (flipping ``c op x``); anything else is unsupported."""
    match node:
        case ir.Compare(op=op, left=ir.NumSignal(name=x), right=ir.Number(value=c)):
            return x, op, c
        case ir.Compare(op=op, left=ir.Number(value=c), right=ir.NumSignal(name=x)):
            return x, _FLIP[op], c
    raise Unsupported("only comparisons of a numeric signal with a constant")


def _steps(interval: ir.Interval | None) -> ir.Interval | None:
    if interval is not None and interval.unit != "steps":
        raise Unsupported("time units: the peers' discrete time counts steps here")
    return interval


def _connective(n, go) -> str:
    """not/and/or/implies, spelled alike in Rye and in rtamt."""
    match n:
        case ir.Not(arg=a):
            return f"(not {go(a)})"
        case ir.And(args=xs):
            return "(" + " and ".join(go(x) for x in xs) + ")"
        case ir.Or(args=xs):
            return "(" + " or ".join(go(x) for x in xs) + ")"
        case ir.Implies(left=a, right=b):
            return f"({go(a)} -> {go(b)})"
    raise Unsupported(f"{type(n).__name__} is not a connective")


# ---------------------------------------------------------------- reelay


def to_reelay(f: ir.Formula) -> str:
    """Rye text for a formula of the common fragment."""
    def iv(i):
        i = _steps(i)
        if i is None:
            return ""
        if i.hi == 0:
            raise Unsupported("reelay reads an upper bound 0 as no bound: [0:0] is [0:]")
        return f"[{i.lo}:{'' if i.hi is None else i.hi}]"

    def go(n) -> str:
        match n:
            case ir.BoolSignal(name=p):
                return f"{{{p}: true}}"
            case ir.Compare():
                x, op, c = _signal_vs_constant(n)
                return f"{{{x} {op} {c!r}}}"
            case ir.Not() | ir.And() | ir.Or() | ir.Implies():
                return _connective(n, go)
            case ir.Iff(left=a, right=b):
                # Rye has no iff: (a and b) or (not a and not b)
                ga, gb = go(a), go(b)
                return f"(({ga} and {gb}) or ((not {ga}) and (not {gb})))"
            case ir.Previously(arg=a):
                return f"(pre {go(a)})"
            case ir.Once(arg=a, interval=i):
                return f"(once{iv(i)} {go(a)})"
            case ir.Historically(arg=a, interval=i):
                return f"(historically{iv(i)} {go(a)})"
            case ir.Since(left=a, right=b, interval=i):
                return f"({go(a)} since{iv(i)} {go(b)})"
        raise Unsupported(f"{type(n).__name__} has no reelay counterpart here")

    return go(f)


class ReelayMonitor:
    """reelay's discrete-timed monitor; ``step(state)`` -> bool. Times are the
    step indices (reelay's discrete time advances by one per update)."""

    def __init__(self, formula: ir.Formula):
        import reelay

        self.pattern = to_reelay(formula)
        self.monitor = reelay.discrete_timed_monitor(pattern=self.pattern, condense=False)
        self.n = 0

    def step(self, state: dict) -> bool:
        s = {k: v for k, v in state.items() if k != "time"}
        s["time"] = self.n
        self.n += 1
        return bool(self.monitor.update(s)["value"])


# ---------------------------------------------------------------- rtamt


def to_rtamt(f: ir.Formula, allow_prev: bool = False) -> str:
    """rtamt discrete-time past STL for a formula of the common fragment.
    Boolean signals are floats 0/1 compared with 0.5; ``previously`` and
    unbounded-above intervals are outside the fragment (see tests/check/test_peers.py).
    ``allow_prev`` translates ``previously`` anyway (rtamt's ``prev`` is true at
    the first step, rvspec's false: fine for timing, off by one verdict)."""
    def iv(i):
        i = _steps(i)
        if i is None:
            return ""
        if i.hi is None:
            raise Unsupported("rtamt bounded operators need a finite upper bound")
        return f"[{i.lo},{i.hi}]"

    def go(n) -> str:
        match n:
            case ir.BoolSignal(name=p):
                return f"({p} >= 0.5)"
            case ir.Compare():
                x, op, c = _signal_vs_constant(n)
                if op in ("==", "!="):
                    raise Unsupported("rtamt's == has robustness 0 when it holds: ambiguous")
                return f"({x} {op} {c!r})"
            case ir.Not() | ir.And() | ir.Or() | ir.Implies():
                return _connective(n, go)
            case ir.Iff(left=a, right=b):
                # rtamt's <-> has robustness -|a - b| (never > 0): spell it out
                # (translating each side twice, so that repeats are noticed)
                return f"(({go(a)} -> {go(b)}) and ({go(b)} -> {go(a)}))"
            case ir.Previously(arg=a) if allow_prev:
                return f"(prev {go(a)})"
            case ir.Previously():
                raise Unsupported("rtamt's prev is true at the first step (rvspec: false)")
            case ir.Once(arg=a, interval=i):
                return temporal(f"(once{iv(i)} {go(a)})")
            case ir.Historically(arg=a, interval=i):
                return temporal(f"(historically{iv(i)} {go(a)})")
            case ir.Since(left=a, right=b, interval=i):
                return temporal(f"({go(a)} since{iv(i)} {go(b)})")
        raise Unsupported(f"{type(n).__name__} has no rtamt counterpart here")

    seen: set[str] = set()

    def temporal(text: str) -> str:
        # rtamt 0.4.10 gets a temporal subformula that occurs twice wrong (each
        # occurrence updates one shared state: `H[1,1] p and H[1,1] p` is not
        # `H[1,1] p`), so such formulas are outside the fragment.
        if text in seen:
            raise Unsupported("rtamt evaluates a repeated temporal subformula wrongly")
        seen.add(text)
        return text

    return go(f)


def signals(f: ir.Node) -> tuple[set[str], set[str]]:
    """(Boolean signals, numeric signals) a formula reads."""
    bools, nums = set(), set()

    def walk(n):
        if isinstance(n, ir.BoolSignal):
            bools.add(n.name)
        elif isinstance(n, ir.NumSignal):
            nums.add(n.name)
        for c in ir.children(n):
            walk(c)

    walk(f)
    return bools, nums


class RtamtMonitor:
    """rtamt's online discrete-time monitor; ``step(state)`` -> bool (robustness
    > 0). Times are the step indices."""

    def __init__(self, formula: ir.Formula):
        import rtamt

        self.text = to_rtamt(formula)
        self.bools, self.nums = signals(formula)
        spec = rtamt.StlDiscreteTimeOnlineSpecification()
        for name in sorted(self.bools | self.nums):
            spec.declare_var(name, "float")
        spec.declare_var("rvspec_out", "float")
        spec.spec = f"rvspec_out = {self.text}"
        spec.parse()
        self.spec = spec
        self.names = sorted(self.bools | self.nums)
        self.n = 0

    def step(self, state: dict) -> bool:
        values = [(k, float(state[k])) for k in self.names]
        rob = self.spec.update(self.n, values)
        self.n += 1
        return rob > 0


# ---------------------------------------------------------------- rtamt robustness


FIRST_STEP = "rvspec_first"  # the extra signals of to_rtamt_robustness: -inf at step 0, +inf after;
TOP = "rvspec_top"  # +inf throughout (true is TOP >= 0, false TOP <= 0)


def to_rtamt_robustness(f: ir.Formula) -> str:
    """rtamt text with the same *robustness* as rvspec's (rvspec/semantics/robustness.py), for
    a wider fragment than ``to_rtamt``: comparisons between any arithmetic expressions
    (== and != included; unary minus as 0 - e, rtamt has none on signals), Boolean signals
    fed as +inf/-inf and compared with 0, ``previously f`` as ``(prev f) and
    (rvspec_first >= 0)`` (rtamt's prev is +inf at step 0, rvspec's -inf: the extra signal
    ``FIRST_STEP``, -inf at step 0 and +inf after, takes the min), true and false compared
    with the signal ``TOP`` (+inf throughout), ``[a:]`` as
    ``once[a,a] once`` / ``historically[a,a] historically`` (and since[0:] as since).
    rtamt's ``<->`` (-|a - b|) is not rvspec's iff: spelled as two implications."""
    seen: set[str] = set()

    def temporal(text: str) -> str:
        if text in seen:  # rtamt 0.4.10's repeated-temporal-subformula bug (see to_rtamt)
            raise Unsupported("rtamt evaluates a repeated temporal subformula wrongly")
        seen.add(text)
        return text

    def num(x) -> str:
        match x:
            case ir.Number(value=v):
                return repr(float(v))
            case ir.NumSignal(name=n):
                return n
            case ir.Arith(op=op, left=a, right=b):
                return f"({num(a)} {op} {num(b)})"
            case ir.Neg(arg=a):
                return f"(0.0 - {num(a)})"
            case ir.Abs(arg=a):
                return f"abs({num(a)})"
        raise Unsupported(f"{type(x).__name__} is not a numeric expression")

    def window(i) -> str:
        return f"[{int(i.lo)},{int(i.hi)}]"

    def go(n) -> str:
        match n:
            case ir.BoolSignal(name=p):
                return f"({p} >= 0.0)"
            case ir.BoolConst(value=v):
                return f"({TOP} {'>=' if v else '<='} 0.0)"
            case ir.Compare(left=ir.Number(), right=ir.Number()):
                raise Unsupported("a comparison of constants is folded to a Boolean")
            case ir.Compare(op=op, left=a, right=b):
                return f"({num(a)} {'!==' if op == '!=' else op} {num(b)})"
            case ir.Not() | ir.And() | ir.Or() | ir.Implies():
                return _connective(n, go)
            case ir.Iff(left=a, right=b):
                return f"(({go(a)} -> {go(b)}) and ({go(b)} -> {go(a)}))"
            case ir.Previously(arg=a):
                return f"({temporal(f'(prev {go(a)})')} and ({FIRST_STEP} >= 0.0))"
        i = _steps(getattr(n, "interval", None))
        match n:
            case ir.Once(arg=a) if i is None:
                return temporal(f"(once {go(a)})")
            case ir.Historically(arg=a) if i is None:
                return temporal(f"(historically {go(a)})")
            case ir.Since(left=a, right=b) if i is None or (i.lo == 0 and i.hi is None):
                return temporal(f"({go(a)} since {go(b)})")
            case ir.Once(arg=a) if i.hi is None:
                return temporal(f"(once[{int(i.lo)},{int(i.lo)}] {temporal(f'(once {go(a)})')})")
            case ir.Historically(arg=a) if i.hi is None:
                return temporal(f"(historically[{int(i.lo)},{int(i.lo)}] "
                                f"{temporal(f'(historically {go(a)})')})")
            case ir.Once(arg=a):
                return temporal(f"(once{window(i)} {go(a)})")
            case ir.Historically(arg=a):
                return temporal(f"(historically{window(i)} {go(a)})")
            case ir.Since(left=a, right=b) if i.hi is not None:
                return temporal(f"({go(a)} since{window(i)} {go(b)})")
        raise Unsupported(f"{type(n).__name__} has no rtamt counterpart here")

    return go(f)


class RtamtRobustness:
    """rtamt's online discrete-time monitor on ``to_rtamt_robustness``'s text; ``step(state)``
    -> its robustness. Times are the step indices."""

    def __init__(self, formula: ir.Formula):
        import rtamt

        self.text = to_rtamt_robustness(formula)
        self.bools, self.nums = signals(formula)
        self.names = sorted(self.bools | self.nums)
        spec = rtamt.StlDiscreteTimeOnlineSpecification()
        for name in self.names + [FIRST_STEP, TOP]:
            spec.declare_var(name, "float")
        spec.declare_var("rvspec_out", "float")
        spec.spec = f"rvspec_out = {self.text}"
        spec.parse()
        self.spec = spec
        self.n = 0

    def step(self, state: dict) -> float:
        inf = float("inf")
        values = [(k, (inf if state[k] else -inf) if k in self.bools else float(state[k]))
                  for k in self.names]
        values += [(FIRST_STEP, -inf if self.n == 0 else inf), (TOP, inf)]
        rob = self.spec.update(self.n, values)
        self.n += 1
        return rob
