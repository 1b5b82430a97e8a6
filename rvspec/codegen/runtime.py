"""The runtime generated monitor modules carry, copied in verbatim: each module
the part of it that its generated code uses.

This file is real, importable Python so that it is linted and tested like the
rest of rvspec, but it must stay self-contained: the standard library and
numpy only, never rvspec. Code generation pastes the definitions a module needs
between the generated header and the generated ``Monitor`` class
(``runtime_source(generated)``, as lark's standalone generator carries only the
parts of lark a parser uses). A definition is needed when the generated code
names it, or a needed definition does: so a module without quantifiers carries
none of ``_Quant``/``_FastQuant``/``_MemoQuant``, one without bounded operators
no ``_Window``, one without a batch of windows none of their batch kernels.
"""

# --- rvspec runtime begins ---
import math as _math
from collections import deque as _deque

import numpy as _np


class MonitorInputError(ValueError):
    """A step or batch lacks a signal the spec reads, or gives a bad value.

    ``step`` is the 0-based step index (None for batch inputs), ``signal``
    the name of the input at fault.
    """

    def __init__(self, message, step=None, signal=None):
        super().__init__(message)
        self.step = step
        self.signal = signal


_EMPTY = frozenset()
_SETS = (set, frozenset)


def _as_state(state, step):
    """A step's state as a dict (the fast path takes dicts as they are)."""
    try:
        return dict(state)
    except (TypeError, ValueError):
        raise MonitorInputError(
            f"{_where(step)}a step must be a mapping from signal names to values, "
            f"got {state!r}", step) from None


def _where(step):
    return "" if step is None else f"step {step}: "


def _missing(name, step, readers):
    return MonitorInputError(
        f"{_where(step)}missing signal '{name}' (read by {', '.join(readers)})", step, name)


def _as_bool(value, name, step):
    if isinstance(value, _np.bool_):
        return bool(value)
    raise MonitorInputError(
        f"{_where(step)}signal '{name}' must be true or false, got {value!r}", step, name)


def _as_number(value, name, step):
    if isinstance(value, (bool, _np.bool_)) or not isinstance(value, (int, float, _np.number)):
        raise MonitorInputError(
            f"{_where(step)}signal '{name}' must be a number, got {value!r}", step, name)
    value = float(value)
    if value != value:
        raise MonitorInputError(f"{_where(step)}signal '{name}' is NaN", step, name)
    return value


def _as_collection(value, name, arity, step):
    """The values a predicate holds for, as a frozenset, checked for shape."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        raise MonitorInputError(
            f"{_where(step)}predicate '{name}' must be given a collection of the values it "
            f"holds for, got {value!r}", step, name)
    try:
        out = frozenset(value)
    except TypeError:
        raise MonitorInputError(
            f"{_where(step)}predicate '{name}' values must be hashable, got {value!r}",
            step, name) from None
    _check_arity(out, name, arity, step)
    return out


def _check_arity(values, name, arity, step):
    for v in values:
        if arity == 1:
            bad = isinstance(v, tuple)
        else:
            bad = not isinstance(v, tuple) or len(v) != arity
        if bad:
            raise MonitorInputError(
                f"{_where(step)}predicate '{name}' takes {arity} argument"
                f"{'' if arity == 1 else 's'}, got the value {v!r}", step, name)
    return values


def _div(a, b, where, step):
    if b == 0:
        raise MonitorInputError(f"{_where(step)}division by zero in {where}", step)
    return a / b


def _check_time(t, last, step):
    if last is not None and not t > last:
        raise MonitorInputError(
            f"{_where(step)}time must increase strictly, got {t!r} after {last!r}", step,
            "time")
    return t


class _Window:
    """``a since[lo:hi] b`` with 0 < lo <= hi < inf: the clock values of the
    steps where ``b`` held and ``a`` has held since, too young to count yet
    (within ``lo``), plus at most one already eligible."""

    __slots__ = ("lo", "hi", "cands")

    def __init__(self, lo, hi):
        self.lo = lo
        self.hi = hi
        self.cands = _deque()

    def update(self, c, a, b):
        cands = self.cands
        if not a:
            cands.clear()
        if b:
            cands.append(c)
        while cands and c - cands[0] > self.hi:
            cands.popleft()
        # An eligible candidate makes every older one redundant.
        while len(cands) > 1 and c - cands[1] >= self.lo:
            cands.popleft()
        return bool(cands) and c - cands[0] >= self.lo

    def copy(self):
        w = _Window(self.lo, self.hi)
        w.cands = _deque(self.cands)
        return w

    def candidates(self):
        return list(self.cands)


def _w_since(state, c, a, b, lo, hi):
    """``a since[lo:hi] b`` as a pure function of an immutable state (for
    per-binding state in quantifier bodies): (new state, verdict).

    States that no longer depend on the clock are made canonical, so that a
    binding can reach a fixed point (see ``_w_live``): a candidate too old to
    ever count again is dropped (clocks increase strictly), and with no upper
    bound a candidate old enough counts for ever, so it becomes -inf."""
    if hi is None:  # the oldest live candidate
        first = None if not a else state
        if b and first is None:
            first = c
        if first is not None and c - first >= lo:
            return -_math.inf, True
        return first, False
    if lo == 0:  # the newest candidate
        last = c if b else (None if not a else state)
        if last is not None and c - last <= hi:
            return last, True
        return None, False
    cands = () if (not a or state is None) else state
    if b:
        cands = cands + (c,)
    i = 0
    while i < len(cands) and c - cands[i] > hi:
        i += 1
    while i + 1 < len(cands) and c - cands[i + 1] >= lo:
        i += 1
    cands = cands[i:]
    return (cands or None), bool(cands) and c - cands[0] >= lo


def _w_live(state):
    """Whether a ``_w_since`` state depends on the clock: one that does not
    (None, no candidate; -inf, a candidate that counts for ever) gives the same
    step at any clock value, which is what lets a binding be skipped."""
    return state is not None and state != -_math.inf


class _Quant:
    """A quantifier over every value: the state of each value seen so far and
    one shared state for all the values not seen yet.

    ``body(bits, x, env, inputs, ctx)`` is one binding's step, returning (new
    bits, verdict, changed); ``touch(env, inputs)`` the values this step's
    events single out. ``ctx`` is everything the body reads that is the same
    for every binding (the enclosing scope's values, and the events of the
    predicates read below without this variable). ``states`` maps a seen
    value to (bits, verdict); ``nbad`` counts seen values whose verdict
    decides the quantifier (False under forall, True under exists).

    The skipping rule: a binding is evaluated when it is touched now, was
    touched or changed at its last evaluation (``active``), or ``ctx`` differs
    from the one of the last step. Any other binding is skipped: at its last
    evaluation its state came out unchanged (bits, verdict, the nested
    quantifiers' states), it held no live window (its step did not read the
    clock), and what it reads is the same now as then (``ctx`` equal, and no
    event mentions its value, then or now), so its step, a function of those
    alone, gives the same result again. The unseen values' state is such a
    binding, never touched (``dlive`` is its ``changed``). A seen value whose
    state equals the unseen values' and that is not touched is forgotten: its
    steps are theirs until an event mentions it. ``exhaustive`` (for tests)
    turns both shortcuts off: every seen value and the unseen state are
    evaluated every step, and nothing is forgotten.

    ``size``: over a finite domain of that many values (``touch`` names only
    them), the unseen values' state counts while fewer than ``size`` values
    have a state of their own; over every value (None) it always counts.
    """

    exhaustive = False

    __slots__ = ("forall", "body", "touch", "init", "idle", "lazy", "clock", "at", "unseen",
                 "default", "dverdict", "dlive", "states", "nbad", "active", "ctx", "result",
                 "nested", "size")

    def __init__(self, forall, body, touch, init, idle=None, lazy=None, clock=None, size=None):
        self.size = size
        self.forall = forall
        self.body = body
        self.touch = touch
        self.init = init
        self.idle = idle
        self.lazy = lazy
        self.clock = clock  # where the step count is in the inputs
        self.at = -1  # the step this quantifier was last stepped at
        self.unseen = object()  # the value standing for every value not seen yet
        self.default = init()
        self.nested = any(b.__class__ is _Quant for b in self.default)
        self.dverdict = forall
        self.dlive = True
        self.states = {}
        self.nbad = 0
        self.active = set()
        self.ctx = None
        self.result = forall

    def copy(self):
        q = _Quant.__new__(_Quant)
        q.forall, q.body, q.touch, q.init = self.forall, self.body, self.touch, self.init
        q.size = self.size
        q.idle, q.unseen, q.nested = self.idle, self.unseen, self.nested
        q.lazy, q.clock, q.at = self.lazy, self.clock, self.at
        q.default = _copy_bits(self.default) if self.nested else self.default
        q.dverdict, q.dlive = self.dverdict, self.dlive
        if not self.states:  # the common case: the unseen values' state copied for a new one
            q.states = {}
        elif self.nested:
            q.states = {v: (_copy_bits(b), ok) for v, (b, ok) in self.states.items()}
        else:
            q.states = self.states.copy()
        q.nbad = self.nbad
        q.active = self.active.copy() if self.active else set()
        q.ctx = self.ctx
        q.result = self.result
        return q

    def _forget(self, v, verdict):
        """``v`` is back in the unseen values' state: one of them again."""
        del self.states[v]
        if verdict != self.forall:
            self.nbad -= 1

    def _idle(self, bits, env, inputs, ctx):
        """The idle step (no event mentions the value) from ``bits`` under
        ``ctx``: (new bits, verdict, whether the idle step from there changes
        nothing), memoised in ``idle`` (one table per scope, shared by every
        instance: see ``first_order.idle_memo_ok`` for why the step depends on
        nothing else)."""
        return _idle_entry(self.idle, self.body, self.unseen, bits, env, inputs, ctx)

    def step(self, env, inputs, ctx):
        """One step of every binding that needs it: (verdict, changed)."""
        if self.idle is not None and not self.exhaustive:
            return self._step_memo(env, inputs, ctx)
        touched = self.touch(env, inputs)
        if ctx != self.ctx or self.exhaustive:
            self.ctx = ctx
            todo = set(self.states)
            todo.update(touched)
            fresh = True
        else:
            fresh = False
            active = self.active
            if active:
                todo = active | touched if touched else active
            elif touched:
                todo = touched
            elif self.dlive:
                todo = ()
            else:
                return self.result, False  # every binding is at a fixed point
        bad = not self.forall
        default = self.default
        dverdict = self.dverdict
        states = self.states
        body = self.body
        nested = self.nested
        settled = not (fresh or self.dlive)  # the unseen values' state stays this step
        active = set()
        changed = False
        lazy = None if self.exhaustive else self.lazy
        for v in todo:
            known = states.get(v)
            if known is None:
                if nested:
                    bits = _copy_bits(default)
                    _rebind(bits, self.unseen, v)
                else:
                    bits = default
                nb, verdict, ch = body(bits, v, env, inputs, ctx)
                ch = True
                if verdict == bad:
                    self.nbad += 1
            else:
                bits, was = known
                if was == dverdict and v not in touched and not self.exhaustive:
                    if lazy is not None:  # its nested quantifiers may lag: bring them up
                        k = inputs[self.clock]
                        for b in bits:
                            if b.__class__ is _Quant:
                                b._sync(k, env + (v,), inputs)
                    if bits == default and not (nested and _mentions(default, v)):
                        self._forget(v, was)
                        continue
                nb, verdict, ch = body(bits, v, env, inputs, ctx)
                if verdict != was:
                    self.nbad += 1 if verdict == bad else -1
                    ch = True
                if (settled and verdict == dverdict and v not in touched and nb == default
                        and not (nested and _mentions(default, v))):
                    # In the unseen values' state now, which stays as it is.
                    self._forget(v, verdict)
                    changed = True
                    continue
            states[v] = (nb, verdict)
            if ch or v in touched:
                changed = True
                # See first_order.lazy_ok: idle steps leave the verdict as it is, and
                # the nested quantifiers catch up with them when next stepped.
                if lazy is None or verdict != self.forall or not lazy(nb, ctx):
                    active.add(v)
        if fresh or self.dlive:
            nb, verdict, ch = body(default, self.unseen, env, inputs, ctx)
            self.default = nb
            self.dlive = ch or verdict != dverdict
            self.dverdict = verdict
            changed = changed or self.dlive
        self.active = active
        return self._conclude(changed)

    def _step_memo(self, env, inputs, ctx):
        """``step`` for a scope with an idle table. An untouched binding's step
        is a lookup, and a binding stays active only while its idle step would
        change it (the lookup says whether the idle step of its new state is
        itself), so the step after a touch is not spent finding that nothing
        changed. Skipping stays sound: a binding left out is untouched under
        the same context, and its idle step from its state was checked to be
        itself. A binding that comes out of its step in the unseen values' new
        state (bits and verdict) is forgotten at once: from the same state,
        untouched bindings take the same steps, and a touched one starts from
        that state. ``changed`` (for a parent) says whether the next step under
        the same context, with no event for the parent's value, could differ:
        only if a binding is touched now or active, or the unseen state is."""
        if self.exhaustive:
            return _Quant.step(self, env, inputs, ctx)
        k = inputs[self.clock]
        if k - self.at > 1 and (self.active or self.dlive):
            self._catch_up(k - self.at - 1, env, inputs)
        self.at = k
        touched = self.touch(env, inputs)
        states = self.states
        if ctx != self.ctx:
            self.ctx = ctx
            todo = list(states)
            todo.extend(v for v in touched if v not in states)
            fresh = True
        else:
            fresh = False
            todo = self.active
            if todo:
                if touched:
                    todo = todo | touched
            elif touched:
                todo = touched
            elif not self.dlive:
                return self.result, False  # every binding is at a fixed point
        return self._advance(env, inputs, ctx, touched, todo, fresh)

    def _catch_up(self, gap, env, inputs):
        """The ``gap`` idle steps this quantifier missed, under the context it
        had: its parent skipped them (``lazy``) because in them no event
        mentioned the parent's value and this context was handed on
        unchanged. Only idle-table lookups: no event is read."""
        ctx = self.ctx
        for _ in range(gap):
            if not (self.active or self.dlive):
                break
            self._advance(env, inputs, ctx, _EMPTY, self.active, False)

    def _sync(self, k, env, inputs):
        """Catch up to the state after step ``k - 1`` (before comparing it)."""
        if k - 1 - self.at > 0:
            if self.active or self.dlive:
                self._catch_up(k - 1 - self.at, env, inputs)
            self.at = k - 1

    def _advance(self, env, inputs, ctx, touched, todo, fresh):
        """The bindings' part of ``_step_memo`` (``todo``: those to step)."""
        states = self.states
        idle = self.idle
        default, dverdict = self.default, self.dverdict
        if fresh or self.dlive:
            out = idle.get((default, ctx)) or self._idle(default, env, inputs, ctx)
            nd, ndv, fixed = out
            self.default, self.dverdict, self.dlive = nd, ndv, not fixed
        else:
            nd, ndv = default, dverdict
        bad = not self.forall
        body = self.body
        nbad = self.nbad
        active = set()
        for v in todo:
            known = states.get(v)
            if v in touched:
                if known is None:
                    bits, was = default, not bad  # the new one counts from here
                else:
                    bits, was = known
                nb, verdict, _ = body(bits, v, env, inputs, ctx)
                out = idle.get((nb, ctx)) or self._idle(nb, env, inputs, ctx)
                fixed = out[0] == nb and out[1] == verdict
            else:
                bits, was = known
                if was == dverdict and bits == default:
                    del states[v]  # its steps are the unseen values' from here
                    if was == bad:
                        nbad -= 1
                    continue
                nb, verdict, fixed = idle.get((bits, ctx)) or self._idle(bits, env, inputs, ctx)
            if verdict == ndv and nb == nd:
                if known is not None:
                    del states[v]
                    if was == bad:
                        nbad -= 1
                continue
            if verdict != was:
                nbad += 1 if verdict == bad else -1
            states[v] = (nb, verdict)
            if not fixed:
                active.add(v)
        self.active = active
        self.nbad = nbad
        if self.size is not None and len(states) >= self.size:
            ndv = self.forall  # every value of the domain has a state: none is unseen
        self.result = (ndv and nbad == 0) if self.forall else (ndv or nbad > 0)
        # Not whether the result changed: a parent that reads it now does not
        # need to read it again while no binding here would change.
        return self.result, bool(touched or active) or self.dlive

    def _conclude(self, changed):
        """The quantifier's verdict from its bindings'; (verdict, whether the
        step changed anything: the verdict included)."""
        dverdict = self.dverdict
        if self.size is not None and len(self.states) >= self.size:
            dverdict = self.forall  # every value of the domain has a state: none is unseen
        if self.forall:
            result = dverdict and self.nbad == 0
        else:
            result = dverdict or self.nbad > 0
        changed = changed or result != self.result
        self.result = result
        return result, changed

    def seen(self):
        """How many values have a state of their own."""
        return len(self.states)

    def seen_nested(self):
        """How many values have a state of their own here and in the nested
        quantifiers of every binding (the memory the quantifier holds)."""
        out = len(self.states)
        for bits in [self.default] + [b for b, _ in self.states.values()]:
            out += sum(q.seen_nested() for q in bits if q.__class__ is _Quant)
        return out

    def falsifier(self):
        """(value, bits) of a binding that falsifies this forall now: the
        smallest seen value in ``_value_order``, else ``_UNSEEN`` when every
        value not seen yet falsifies it; None when it holds."""
        bad = not self.forall
        values = [v for v, (_, ok) in self.states.items() if ok == bad]
        if values:
            v = min(values, key=_value_order)
            return v, self.states[v][0]
        if self.dverdict == bad:
            return _UNSEEN, self.default
        return None

    def __eq__(self, other):
        # Same verdicts now and ever after: the same states for the same values
        # (what ``ctx`` and ``active`` record only saves work).
        return (other.__class__ is _Quant and self.body is other.body
                and self.dverdict == other.dverdict and self.default == other.default
                and self.states == other.states)

    __hash__ = None


#: How a witness names the values not seen yet (they all falsify alike).
_UNSEEN = "(any value not seen so far)"


def _value_order(v):
    """Numbers by value before everything else by text: a stable order, the
    same in every process, for choosing the witness."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return (0, v, "")
    return (1, 0, str(v))


def _witness(quant, tree):
    """{variable: value as text} of a falsifying binding of ``quant`` (a
    forall that is false now), following ``tree`` (variable, ((slot,
    subtree), ...)) into the nested foralls that are false for it."""
    var, children = tree
    value, bits = quant.falsifier()
    out = {var: str(value)}
    for slot, sub in children:
        inner = bits[slot]
        if not inner.result:
            out.update(_witness(inner, sub))
            break
    return out


def _monitor_witness(monitor, table, properties, name):
    """``Monitor.witness``: the first forall of ``table[name]`` (slot, tree)
    that is false now names the binding; None if there is none."""
    if name not in properties:
        raise KeyError(f"no property named {name!r} (the spec has: {', '.join(properties)})")
    for slot, tree in table.get(name, ()):
        quant = getattr(monitor, slot)
        if not quant.result:
            return _witness(quant, tree)
    return None


def _copy_bits(bits):
    return tuple([b.copy() if b.__class__ is _Quant else b for b in bits])


def _rebind(bits, old, new):
    """Copied bits of the unseen values' binding made the bits of value ``new``.

    A nested quantifier that compares its variable with this one (``Y == X``)
    keeps a state for "Y is X's value": in the unseen values' binding it is
    keyed by their stand-in ``old`` (X's value, whatever it is), and in the
    binding of ``new`` it must be keyed by ``new``. Without this, the copy
    would keep Y = ``old`` as some other value and start Y = ``new`` afresh,
    as if X == Y had been false until now. The other values keep their
    states: a value b that events named at Y's places has the same history
    under X = b as under the stand-in, since an event naming b at X's places
    would have made X = b seen before now. At any depth."""
    for q in bits:
        if q.__class__ is not _Quant:
            continue
        states = q.states
        entry = states.pop(old, None)
        if entry is not None:
            prev = states.get(new)
            if prev is not None and prev[1] != q.forall:
                q.nbad -= 1
            states[new] = entry
            if old in q.active:
                q.active.discard(old)
                q.active.add(new)
        if q.nested:
            _rebind(q.default, old, new)
            for b, _ in states.values():
                _rebind(b, old, new)
    return bits


def _mentions(bits, v):
    """Whether a nested quantifier in ``bits`` keeps a state of its own for
    ``v``. A binding of ``v`` equal to the unseen values' may be forgotten only
    if not: otherwise, in the unseen values' binding, that state stands for
    "some value other than X" that would become X's own if ``v`` came back
    through ``_rebind``."""
    for q in bits:
        if q.__class__ is _Quant:
            if v in q.states:
                return True
            if q.nested and (_mentions(q.default, v)
                             or any(_mentions(b, v) for b, _ in q.states.values())):
                return True
    return False


def _idle_entry(idle, body, unseen, bits, env, inputs, ctx):
    """The idle step (no event mentions the value) from ``bits`` under ``ctx``
    in the table ``idle``: [new bits, verdict, whether the idle step from there
    changes nothing], worked out by ``body`` for ``unseen`` the first time."""
    key = (bits, ctx)
    out = idle.get(key)
    if out is None:
        nb, verdict, _ = body(bits, unseen, env, inputs, ctx)
        out = idle[key] = [nb, verdict, None]  # None while being worked out
        if nb == bits:
            out[2] = True  # the same step again
        else:
            then = _idle_entry(idle, body, unseen, nb, env, inputs, ctx)
            out[2] = then[0] == nb and then[1] == verdict
    return out


def _touched_entry(table, step, idle, body, pairs, bits, ctx, atoms, env, inputs):
    """The touched step of a flat nested scope's binding from ``bits`` under
    ``ctx`` with its atoms' values ``atoms``, in ``table`` (``_qtm<key>``):
    (new bits, verdict, whether the idle step from there is itself, the
    interned (bits, verdict)), worked out by ``step`` (``_qtb<key>``) the
    first time; see ``first_order.ScopeWriter._touched_table``."""
    nb, verdict, _ = step(bits, _NOWHERE, env, inputs, ctx, atoms)
    e = idle.get((nb, ctx)) or _idle_entry(idle, body, _NOWHERE, nb, env, inputs, ctx)
    pair = (nb, verdict)
    out = table[(bits, ctx) + atoms] = (nb, verdict, e[0] == nb and e[1] == verdict,
                                        pairs.setdefault(pair, pair))
    return out


#: The stand-in of the values not seen yet in a flat nested quantifier of a
#: ``_FastQuant`` (no event holds it).
_NOWHERE = object()

#: How many fields a flat nested quantifier takes in a ``_FastQuant``
#: binding, from its offset o: [o] the step it was last stepped at, [o+1] its
#: context then, [o+2] the unseen values' bits, [o+3] their verdict, [o+4]
#: whether their idle step changes them, [o+5] {value: (bits, verdict)} of
#: the seen values, [o+6] how many of them decide it, [o+7] those whose idle
#: step changes them (a tuple, None for none). In a seen value's binding
#: (a tuple) [o+5] is None and the dict is ``_FastQuant.nests[j][value]``: a
#: tuple holding a dict is tracked by the garbage collector for as long as it
#: lives, one of atoms and tuples of atoms only until its first collection,
#: and tens of thousands of tracked bindings made it run full collections.
_FQ_FIELDS = 8


def _fq_new_inner(init, forall):
    """The fields of a fresh flat nested quantifier (see ``_FQ_FIELDS``)."""
    return [-1, None, init(), forall, True, {}, 0, None]


def _fq_as_quant(b, o, scope, clock):
    """The flat nested quantifier at offset ``o`` of a ``_FastQuant`` binding
    ``b`` as a ``_Quant`` in the same state (for witnesses: ``falsifier``,
    ``result``)."""
    forall, body, touch, idle, init, _ = scope
    q = _Quant(forall, body, touch, init, idle, None, clock)
    q.at, q.ctx, q.default, q.dverdict, q.dlive = b[o], b[o + 1], b[o + 2], b[o + 3], b[o + 4]
    q.states, q.nbad, q.active = dict(b[o + 5]), b[o + 6], set(b[o + 7] or ())
    q.result = (q.dverdict and q.nbad == 0) if forall else (q.dverdict or q.nbad > 0)
    return q


class _FastQuant:
    """A top-level quantifier over every value whose step is generated for
    its scope (``first_order.fast_ok``: the scope has no temporal node of its
    own and no comparison, its nested quantifiers are flat and read only
    atoms that mention its variable, and an idle step leaves a binding's
    verdict at the one that does not decide the quantifier). A generated
    subclass (``_QF<key>``) sets ``step``.

    The same states, steps and skipping as a ``_Quant`` of that scope with
    its ``lazy`` shortcut, on plain values: a binding is one tuple, (verdict,
    then the fields of each nested quantifier: ``_FQ_FIELDS``), instead of a
    tuple of ``_Quant`` objects, and ``step`` is one generated function with
    the binding's and the nested quantifiers' steps inlined. A binding holds
    only atoms, tuples of atoms and one dict of them per nested quantifier,
    so the garbage collector stops tracking it: with tens of thousands of
    live values its full collections would otherwise cost a quarter of the
    time. The unseen values' binding is a list, stepped in place by the
    generated ``bind`` (``_qfbind<key>``, ``_qfin<key>``).

    What ``_rebind`` and ``_mentions`` do for a ``_Quant`` is nothing here:
    the nested quantifiers read only atoms that mention this variable, so the
    unseen values' binding (whose value no event holds) never gets a nested
    value with a state of its own, and a new binding, a copy of it, has none
    either.
    """

    enabled = True  # False (for tests): generated modules make the generic ``_Quant``

    __slots__ = ("forall", "bind", "scopes", "clock", "unseen", "default", "dverdict", "dlive",
                 "states", "nbad", "active", "ctx", "result", "nests", "zctx",
                 # _MemoQuant's (one layout for both, so that it can turn into this class)
                 "ids", "table", "memos", "memo", "dsid", "looked", "misses",
                 "review", "limit")

    def __init__(self, forall, bind, scopes, clock):
        self.forall = forall
        self.bind = bind  # the binding step (the generated ``_qfbind<key>``)
        # per nested quantifier: (forall, body, touch, idle, init, pairs)
        self.scopes = scopes
        self.clock = clock
        self.unseen = object()
        self.default = [forall]
        for s in scopes:
            self.default += _fq_new_inner(s[4], s[0])
        self.dverdict = forall
        self.dlive = True
        self.states = {}  # value -> binding (a tuple)
        self.nests = tuple({} for _ in scopes)  # per nested quantifier: value -> its dict
        self.nbad = 0
        self.active = set()
        self.ctx = None
        self.zctx = None  # what an idle step hands the nested quantifiers under ctx
        self.result = forall

    def copy(self):
        q = self.__class__.__new__(self.__class__)
        q.forall, q.bind = self.forall, self.bind
        q.scopes, q.clock, q.unseen = self.scopes, self.clock, self.unseen
        q.default = list(self.default)
        for o in range(1, len(q.default), _FQ_FIELDS):
            q.default[o + 5] = dict(q.default[o + 5])
        q.dverdict, q.dlive = self.dverdict, self.dlive
        q.states = dict(self.states)  # tuples of atoms: shared
        q.nests = tuple({v: dict(d) for v, d in nest.items()} for nest in self.nests)
        q.nbad = self.nbad
        q.active = set(self.active)
        q.ctx, q.zctx, q.result = self.ctx, self.zctx, self.result
        return q

    def seen(self):
        """How many values have a state of their own."""
        return len(self.states)

    def seen_nested(self):
        """How many values have a state of their own here and in the nested
        quantifiers of every binding."""
        return len(self.states) + sum(len(d) for nest in self.nests for d in nest.values())

    def falsifier(self):
        """As ``_Quant.falsifier``; the bits are the binding's nested
        quantifiers as ``_Quant`` objects."""
        bad = not self.forall
        values = [v for v, b in self.states.items() if b[0] == bad]
        if values:
            v = min(values, key=_value_order)
            return v, self._as_bits(self.states[v], v)
        if self.dverdict == bad:
            return _UNSEEN, self._as_bits(self.default)
        return None

    def _as_bits(self, b, v=_NOWHERE):
        """The nested quantifiers of the binding ``b`` (of the seen value
        ``v``; by default the unseen values' list) as ``_Quant`` objects."""
        if v is not _NOWHERE:
            b = list(b)
            for j, nest in enumerate(self.nests):
                b[1 + j * _FQ_FIELDS + 5] = nest[v]
        return tuple(_fq_as_quant(b, 1 + j * _FQ_FIELDS, s, self.clock)
                     for j, s in enumerate(self.scopes))


def _mq_freeze(b):
    """A ``_FastQuant`` list binding as one hashable value: (verdict, then
    per nested quantifier its context, unseen values' bits, verdict and
    liveness, its seen values' (bits, verdict) as a frozenset of items, its
    count of deciding values, its values left to step as a frozenset). The
    step count is left out: see ``_MemoQuant``."""
    out = [b[0]]
    for o in range(1, len(b), _FQ_FIELDS):
        ac = b[o + 7]
        out += (b[o + 1], b[o + 2], b[o + 3], b[o + 4], frozenset(b[o + 5].items()), b[o + 6],
                frozenset(ac) if ac else None)
    return tuple(out)


def _mq_thaw(s, at):
    """The list binding of a frozen one (``_mq_freeze``), last stepped at ``at``."""
    b = [s[0]]
    for o in range(1, len(s), _FQ_FIELDS - 1):
        cx, dd, dv, dl, st, nbad, ac = s[o:o + 7]
        b += (at, cx, dd, dv, dl, dict(st), nbad, tuple(ac) if ac else None)
    return b


class _MemoQuant(_FastQuant):
    """A ``_FastQuant`` whose bindings' steps are memoised whole: a binding is
    a number (``sid``) standing for its frozen state (``_mq_freeze``), and a
    step of it is a lookup (sid, what this step's events say of its value)
    -> (new sid, verdict, whether its idle step is itself), made on a miss by
    the generated binding step (``bind``) on the thawed state.

    Why a binding's step is a function of that key alone (the context ``C``
    aside, which selects the table): in ``fast_ok``'s fragment a binding reads
    its own state, ``C``, and the events its atoms can match; every atom
    mentions the variable, so these are the event tuples with the value at the
    atom's places, and the generated ``sig`` gives each such tuple with those
    places cut out, per atom shape; the variable is compared with nothing
    else (no comparison in the fragment), and nothing reads the clock (no
    bounded operator, no temporal node in the scope itself). The other values
    in a state (the nested quantifiers' seen values) and in ``sig`` are kept
    as they are, so the key is the whole of what the step reads.

    The step count drops out because bindings are stepped eagerly: one whose
    idle step is not itself stays in ``active`` and is stepped every step, so
    a binding is thawed as stepped at the step before; one left alone is at a
    fixed point, where the missed idle steps (``_FastQuant``'s lazy catch-up)
    change nothing. Values equal to the unseen values' state, while that one
    stays, are forgotten as in ``_FastQuant``.

    The tables are caches keyed by contents, shared by copies; a table that
    outgrows the live bindings (``limit``) is rebuilt from them. Where a log
    keeps making states never seen before (say, a new nested value in every
    event), lookups miss, and a miss costs about six of ``_FastQuant``'s
    binding steps (two binding steps, thawing, freezing), a hit about 0.6 of
    one: the memo pays while at most about one lookup in 16 misses (measured
    on churn with a share of the opens in modes of their own:
    ``bench/first_order.py --fresh-share``). When more miss over a window,
    the quantifier turns into its ``_FastQuant`` (``fast``) for good, same
    state. ``enabled`` (for tests) off: generated modules make the
    ``_FastQuant``."""

    enabled = True
    window = 256  # misses between reviews of the miss rate
    most_missed = 16  # fall back when more than 1 lookup in this many misses
    room = 4096  # states the table may hold beyond the live ones before it is compacted
    fast = None  # the _FastQuant class of the scope (generated subclass)
    sig = None  # inputs -> {value: its events, per atom shape} (generated)

    __slots__ = ()

    def __init__(self, forall, bind, scopes, clock):
        _FastQuant.__init__(self, forall, bind, scopes, clock)
        self.ids, self.table = {}, []
        self.limit = self.room  # table size at which it is compacted (after a step)
        self.looked = self.misses = 0
        self.review = self.window
        self.dsid = self._intern(_mq_freeze(self.default))
        self.memos, self.memo = {}, None

    def _intern(self, s):
        sid = self.ids.get(s)
        if sid is None:
            if len(self.table) >= self.limit:
                self.review = 0  # compacted after this step (not in it: sids are in use)
            sid = self.ids[s] = len(self.table)
            self.table.append(s)
        return sid

    def _compact(self):
        """New tables holding only the live bindings' states (a copy may hold
        the old ones), the memos emptied; the limit follows the live count."""
        live = {self.dsid, *self.states.values()}
        old = self.table
        self.ids, self.table = {}, []
        renum = {}
        for sid in live:
            s = old[sid]
            renum[sid] = self.ids[s] = len(self.table)
            self.table.append(s)
        self.dsid = renum[self.dsid]
        self.states = {v: renum[sid] for v, sid in self.states.items()}
        self.memos, self.memo, self.ctx = {}, None, None  # ctx None: the next step sets memo
        self.limit = 2 * len(self.table) + self.room

    def _miss(self, key, x, inputs, C):
        """Work out the memo entry ``key`` (see the class) by stepping the
        thawed binding of ``x`` in this step."""
        self.misses += 1
        steps = self.clock
        n = inputs[steps]
        b = _mq_thaw(self.table[key[0]], n - 1)
        b[0] = self.bind(b, x, inputs, C, n)[0]
        s = _mq_freeze(b)
        nsid = self._intern(s)
        # its idle step: no event holds x
        idle = (_EMPTY,) * steps + (n + 1,) + inputs[steps + 1:]
        b = _mq_thaw(s, n)
        b[0] = self.bind(b, x, idle, C, n + 1)[0]
        entry = (nsid, s[0], _mq_freeze(b) == s)
        memo = self.memo
        if len(memo) >= self.limit:
            memo.clear()
        memo[key] = entry
        return entry

    def step(self, env, inputs, C):
        sig = self.sig(inputs)
        states = self.states
        if C != self.ctx:
            # every binding is stepped: its context changed
            self.ctx = C
            memo = self.memo = self.memos.setdefault(C, {})
            todo = list(states)
            if sig:
                todo += [v for v in sig if v not in states]
            settled = False
        else:
            memo = self.memo
            settled = not self.dlive
            todo = self.active
            if todo:
                if sig:
                    todo = todo | sig.keys()
            elif sig:
                todo = sig
            elif settled:
                return self.result, False  # every binding is at a fixed point
        self.looked += len(todo)
        dsid = self.dsid
        table = self.table
        bad = not self.forall
        nbad = self.nbad
        active = set()
        for x in todo:
            sid = states.get(x)
            g = sig.get(x)
            key = (dsid if sid is None else sid, frozenset(g) if g else None)
            nsid, verdict, fixed = memo.get(key) or self._miss(key, x, inputs, C)
            if sid is None:
                if nsid == dsid and settled:
                    continue  # still in the unseen values' state, which stays
                states[x] = nsid
                if verdict == bad:
                    nbad += 1
            else:
                if nsid == sid and fixed:
                    continue
                was = table[sid][0]
                if nsid == dsid and settled:
                    del states[x]  # back in the unseen values' state, which stays
                    if was == bad:
                        nbad -= 1
                    continue
                states[x] = nsid
                if verdict != was:
                    nbad += 1 if verdict == bad else -1
            if not fixed:
                active.add(x)
        changed = bool(active)
        if not settled:
            key = (dsid, None)
            nsid, verdict, fixed = memo.get(key) or self._miss(key, self.unseen, inputs, C)
            self.dsid = nsid
            self.dverdict = verdict
            self.dlive = not fixed
            changed = True
        self.nbad = nbad
        self.active = active
        dverdict = self.dverdict
        result = (dverdict and nbad == 0) if self.forall else (dverdict or nbad > 0)
        self.result = result
        if self.misses >= self.review:
            self._review(inputs[self.clock])
        return result, changed

    def _review(self, n):
        """After step ``n``, when ``window`` more lookups missed or the table
        is full: become the ``_FastQuant`` if more than one in ``most_missed``
        of the lookups since the last review missed; compact a full table."""
        if self.misses >= self.window:
            if self.misses * self.most_missed > self.looked:
                self._to_fast(n)
                return
            self.looked = self.misses = 0
        if len(self.table) >= self.limit:
            self._compact()
        self.review = self.window

    def _to_fast(self, n):
        """This quantifier as its ``_FastQuant``, in the same state."""
        table = self.table
        nests = tuple({} for _ in self.scopes)
        states = {}
        for v, sid in self.states.items():
            b = _mq_thaw(table[sid], n)
            for j, nest in enumerate(nests):
                o = 1 + j * _FQ_FIELDS + 5
                nest[v] = b[o]
                b[o] = None
            states[v] = tuple(b)
        self.states, self.nests = states, nests
        self.default = _mq_thaw(table[self.dsid], n)
        self.ctx = None  # the next step works out the idle contexts and steps every binding
        self.ids = self.table = self.memos = self.memo = None
        self.__class__ = self.fast

    def copy(self):
        q = self.__class__.__new__(self.__class__)
        q.forall, q.bind = self.forall, self.bind
        q.scopes, q.clock, q.unseen = self.scopes, self.clock, self.unseen
        q.default, q.nests, q.zctx = self.default, self.nests, self.zctx  # unused here
        q.dverdict, q.dlive = self.dverdict, self.dlive
        q.states = dict(self.states)
        q.nbad = self.nbad
        q.active = set(self.active)
        q.ctx, q.result = self.ctx, self.result
        # shared caches: entries are never changed, only added (see _compact)
        q.ids, q.table = self.ids, self.table
        q.memos, q.memo, q.dsid = self.memos, self.memo, self.dsid
        q.looked, q.misses, q.review, q.limit = self.looked, self.misses, self.review, self.limit
        return q

    def seen_nested(self):
        table = self.table
        return len(self.states) + sum(
            len(table[sid][o]) for sid in self.states.values()
            for o in range(5, len(table[sid]), _FQ_FIELDS - 1))

    def falsifier(self):
        bad = not self.forall
        table = self.table
        values = [v for v, sid in self.states.items() if table[sid][0] == bad]
        if values:
            v = min(values, key=_value_order)
            return v, self._as_bits(_mq_thaw(self.table[self.states[v]], -1))
        if self.dverdict == bad:
            return _UNSEEN, self._as_bits(_mq_thaw(self.table[self.dsid], -1))
        return None


#: An unbound place in ``_RelQuant``'s join enumeration.
_RQ_FREE = object()
_RQ_NONE = frozenset()


def _rq_key(t, pos):
    """The tuple ``t`` cut to the places ``pos``, in that order."""
    return tuple([t[p] for p in pos])


class _RelQuant:
    """A closed quantifier over every value evaluated as relations: each node
    of its body keeps the finite set of the tuples (over the node's free
    variables, sorted by name) where it is true (polarity True) or false
    (polarity False), and each step works out what changed in each set from
    what changed in its inputs (``first_order.rel_plan`` builds the plan and
    says why each node's set is finite and its delta rule right).

    ``plan`` is a tuple of nodes in dependency order, each ``(op, pol, ...)``;
    a literal is a node read with or without a negation, and the set a
    literal names is its node's set (a negation flips what the set means, not
    the set). The value of the closed ``root`` node is the quantifier's
    verdict. ``wit`` describes the foralls a witness reads (``falsifier``).
    A generated subclass (``_QR<key>``) has the same step written out
    (``first_order.RelStepWriter``); this class's own ``step`` interprets the
    plan (``generated`` off, for tests: the two are checked against each
    other). ``enabled`` off (for tests) makes generated modules use the
    binding by binding runtime instead."""

    enabled = True
    generated = True

    indexes = ()  # (node, places) of the indexes a generated step reads (subclasses)
    dicts = ()  # nodes whose ``aux`` is a dict for a generated step (subclasses)

    __slots__ = ("plan", "root", "wit", "n", "sets", "delta", "ix", "aux", "result")

    def __init__(self, plan, root, wit):
        self.plan, self.root, self.wit = plan, root, wit  # root: (node, want)
        self.n = 0
        self.sets = [set() for _ in plan]
        self.delta = [None] * len(plan)
        self.ix = [{} for _ in plan]  # node -> {places: {key: set of tuples}}
        for i, pos in self.indexes:
            self.ix[i][pos] = {}
        self.aux = [None] * len(plan)  # counts (count), last delta (prev)
        for i, node in enumerate(plan):
            if node[0] == "count" or i in self.dicts:
                self.aux[i] = {}
        self.result = None

    def copy(self):
        q = self.__class__.__new__(self.__class__)  # a generated subclass stays one
        q.plan, q.root, q.wit, q.n, q.result = self.plan, self.root, self.wit, self.n, self.result
        q.sets = [set(s) for s in self.sets]
        q.delta = list(self.delta)  # deltas are never changed once made
        q.ix = [{p: {k: v.copy() for k, v in ix.items()} for p, ix in d.items()}
                for d in self.ix]
        q.aux = [dict(a) if a.__class__ is dict else a for a in self.aux]
        return q

    # -- sets, indexes

    def _index(self, i, pos):
        """Node ``i``'s tuples by their values at ``pos``, kept up to date."""
        d = self.ix[i]
        ix = d.get(pos)
        if ix is None:
            ix = d[pos] = {}
            for t in self.sets[i]:
                k = _rq_key(t, pos)
                s = ix.get(k)
                if s is None:
                    ix[k] = {t}
                else:
                    s.add(t)
        return ix

    def _apply(self, i, add, rem):
        """Node ``i``'s set gains ``add`` and loses ``rem`` (disjoint, ``add``
        new, ``rem`` present); its indexes follow; they are its delta."""
        s = self.sets[i]
        if rem:
            s -= rem
        if add:
            s |= add
        for pos, ix in self.ix[i].items():
            for t in rem:
                k = _rq_key(t, pos)
                b = ix[k]
                b.discard(t)
                if not b:
                    del ix[k]
            for t in add:
                k = _rq_key(t, pos)
                b = ix.get(k)
                if b is None:
                    ix[k] = {t}
                else:
                    b.add(t)
        self.delta[i] = (add, rem) if add or rem else None

    def _holds(self, child, want, u):
        """A literal over node ``child`` whose set means its true tuples when
        ``want`` (else its false ones), at tuple ``u``; for a guarded or a
        pointwise node, the node's value (``want``) or its negation."""
        node = self.plan[child]
        if node[1] == "G":
            return (_rq_key(u, node[3]) not in self.sets[node[6]]
                    or u in self.sets[child]) == want
        if node[1] == "P":
            return self._pwv(child, u) == want
        if self.n == 0 and self.plan[child][0] == "prev" and not self.plan[child][3]:
            # previously of a polarity-False literal, false everywhere at step 0: the
            # literal (the node, or its negation when ``want``) is ``want`` there
            return want
        return (u in self.sets[child]) == want

    def _pwv(self, i, u):
        """The value of pointwise node ``i`` at tuple ``u``."""
        env = list(u) + [None] * (self.plan[i][3] - len(u))
        return self._pw(self.plan[i][2], env)

    def _pw(self, e, env):
        op = e[0]
        if op == "lit":
            _, c, want, slots = e
            key = tuple([env[j] for j in slots])
            if _RQ_FREE in key:  # a value in no set: each set's default there
                node = self.plan[c]
                if node[1] == "G":
                    g = tuple([key[j] for j in node[3]])
                    v = _RQ_FREE in g or g not in self.sets[node[6]]
                    return v == want
                return not want  # a set holds no tuple with it: (False == want)
            return self._holds(c, want, key)
        if op == "not":
            return not self._pw(e[1], env)
        if op == "and":
            return all(self._pw(x, env) for x in e[1])
        if op == "or":
            return any(self._pw(x, env) for x in e[1])
        _, slot, sub, cands = e
        values = {_RQ_FREE}
        for c, at, bpos, bslots in cands:
            key = tuple([env[j] for j in bslots])
            if _RQ_FREE in key:
                continue  # no tuple of a set holds a value in no set
            rows = self._index(c, bpos).get(key, ()) if bpos else self.sets[c]
            values.update(t[at] for t in rows)
        want = op == "ex"
        for v in values:
            env[slot] = v
            if self._pw(sub, env) == want:
                env[slot] = None
                return want
        env[slot] = None
        return not want

    # -- a step

    def step(self, env, inputs, ctx):
        """One step: (verdict, changed) as ``_Quant.step``."""
        plan, sets, delta = self.plan, self.sets, self.delta
        first = self.n == 0
        for i, node in enumerate(plan):
            op = node[0]
            if op == "pred":
                self._pred(i, node, inputs)
            elif op == "bool":
                now = {()} if ctx[node[2]] else _RQ_NONE
                had = bool(sets[i])
                if bool(now) != had:
                    self._apply(i, set(now), set() if now else {()})
                else:
                    delta[i] = None
            elif op == "const":
                delta[i] = None
            elif op == "join":
                self._join(i, node, first)
            elif op == "count":
                self._count(i, node)
            elif op == "prev":
                last = self.aux[i]
                if last is not None:
                    self._apply(i, last[0], last[1])
                else:
                    delta[i] = None
                self.aux[i] = delta[node[2]]
            elif op == "once" or op == "hist":
                self._accumulate(i, node, first)
            elif op == "since":
                self._since(i, node, first)
            elif op == "ghist":
                self._ghist(i, node, first)
            elif op == "pw":
                delta[i] = None  # evaluated where read
        self.n += 1
        verdict = (() in sets[self.root[0]]) == self.root[1]
        changed = verdict != self.result
        self.result = verdict
        return verdict, changed

    def _pred(self, i, node, inputs):
        """The tuples of this step's events of the predicate that fit the
        atom (its constants, its repeated variables), cut to its variables."""
        _, _, p, arity, out, consts, eqs = node
        events = inputs[p]
        s = self.sets[i]
        if not events and not s:
            self.delta[i] = None
            return
        new = set()
        if arity == 1:
            for v in events:
                new.add((v,))
        else:
            for t in events:
                if consts and any(t[a] != c for a, c in consts):
                    continue
                if eqs and any(t[a] != t[b] for a, b in eqs):
                    continue
                new.add(_rq_key(t, out))
        if new == s:
            self.delta[i] = None
        else:
            self._apply(i, new - s, s - new)

    def _count(self, i, node):
        """Union or projection: a tuple is in the set while at least one
        child tuple cuts to it (counted per tuple)."""
        counts = self.aux[i]
        touched = set()
        for child, keep in node[2]:
            d = self.delta[child]
            if d is None:
                continue
            add, rem = d
            for t in rem:
                k = _rq_key(t, keep)
                counts[k] -= 1
                touched.add(k)
            for t in add:
                k = _rq_key(t, keep)
                counts[k] = counts.get(k, 0) + 1
                touched.add(k)
        if not touched:
            self.delta[i] = None
            return
        s = self.sets[i]
        add, rem = set(), set()
        for k in touched:
            c = counts[k]
            if c <= 0:
                del counts[k]
                if k in s:
                    rem.add(k)
            elif k not in s:
                add.add(k)
        self._apply(i, add, rem)

    def _accumulate(self, i, node, first):
        """once/historically of a literal: the set grows by the literal's new
        tuples (once with polarity True, historically with polarity False) or
        keeps the tuples the literal keeps (the other two), from the
        literal's whole set at step 0."""
        op, pol, child = node[0], node[1], node[2]
        if first:
            self._apply(i, set(self.sets[child]), set())
            return
        d = self.delta[child]
        if d is None:
            self.delta[i] = None
            return
        s = self.sets[i]
        if (op == "once") == pol:  # union of the literal's sets
            add = {t for t in d[0] if t not in s}
            self._apply(i, add, set())
        else:  # intersection of the literal's sets
            rem = {t for t in d[1] if t in s}
            self._apply(i, set(), rem)

    def _since(self, i, node, first):
        """``a since b`` over ``b``'s variables (``a``'s are among them).
        Polarity True: S = T_b | {t in S' : a(t)}; polarity False (the false
        tuples): F = {t in F_b : t in F' or not a(t)}; S = the set of b at
        step 0."""
        _, pol, a, awant, apos, b = node
        s = self.sets[i]
        bset = self.sets[b]
        if first:
            self._apply(i, set(bset), set())
            return
        da, db = self.delta[a], self.delta[b]
        if da is None and db is None:
            self.delta[i] = None
            return
        add, rem = set(), set()
        # where a's value changed: the tuples of the set (polarity True) or of b's
        # (polarity False) with those values at a's places
        moved = ()
        if da is not None:
            ix = self._index(i if pol else b, apos)
            moved = [t for u in (da[0] | da[1]) for t in ix.get(u, ())]
        if pol:
            cands = set(moved)
            if db is not None:
                add = {t for t in db[0] if t not in s}
                cands |= db[1]
            for t in cands:
                if t in s and t not in bset and not self._holds(a, awant, _rq_key(t, apos)):
                    rem.add(t)
        else:
            cands = set(moved)
            if db is not None:
                cands |= db[0]
                rem = {t for t in db[1] if t in s}
            for t in cands:
                if t not in s and t in bset and not self._holds(a, awant, _rq_key(t, apos)):
                    add.add(t)
        self._apply(i, add, rem)

    def _ghist(self, i, node, first):
        """historically (A -> B) as ``not G or t in S`` (``first_order.
        RelPlanner._guarded_hist``): new values of G (``once A``) bring B's
        tuples there; a tuple of S goes when A holds and B does not."""
        _, _, a, apos, b, bpos, g = node
        s, bset, aset = self.sets[i], self.sets[b], self.sets[a]
        dg = self.delta[g]
        fresh = dg[0] if dg is not None else ()
        add, rem = set(), set()
        n = self.arity(i)
        shared = tuple(j for j, p in enumerate(bpos) if p in apos)
        for u in fresh:
            t0 = [None] * n
            for j, p in enumerate(apos):
                t0[p] = u[j]
            key = tuple([t0[bpos[j]] for j in shared])
            rows = self._index(b, shared).get(key, ()) if shared else bset
            for w in rows:
                t = list(t0)
                for j, p in enumerate(bpos):
                    t[p] = w[j]
                add.add(tuple(t))
        if not first:
            da, db = self.delta[a], self.delta[b]
            cands = set()
            if da is not None:
                ix = self._index(i, apos)
                for u in da[0]:
                    if u not in fresh:
                        cands.update(ix.get(u, ()))
            if db is not None:
                ix = self._index(i, bpos)
                for w in db[1]:
                    cands.update(ix.get(w, ()))
            for t in cands:
                if _rq_key(t, apos) in aset and _rq_key(t, bpos) not in bset:
                    rem.add(t)
        self._apply(i, add - s, rem)

    def arity(self, i):
        """How many places the tuples of guarded node ``i`` have."""
        node = self.plan[i]
        return len(set(node[3]) | set(node[5]))

    def _join(self, i, node, first):
        """The tuples over the node's variables that every generator holds
        (polarity-True literals with finite sets, covering the variables) and
        every filter (any literal over some of them) lets through. Each step
        re-checks the tuples at the values where some input changed: those
        the set had there, and those the generators make there now."""
        _, _, gens, filters, nvars = node
        delta = self.delta
        full = first or (self.n == 1 and any(
            self.plan[c][0] == "prev" and not self.plan[c][3] for c, _, _ in filters))
        if not full:
            for c, _, pos in filters:
                if self.plan[c][1] in ("G", "P"):
                    full = True  # interpreted: no deltas kept for these
                    break
                if not pos and delta[c] is not None:
                    full = True  # a closed filter changed: every tuple may
                    break
        s = self.sets[i]
        if full:
            new = set()
            self._enum(gens, filters, [_RQ_FREE] * nvars, new)
            self._apply(i, new - s, s - new)
            return
        cands = set()
        for c, pos in gens:
            d = delta[c]
            if d is not None:
                self._seek(i, gens, filters, nvars, pos, d, cands)
        for c, _, pos in filters:
            d = delta[c]
            if d is not None:
                self._seek(i, gens, filters, nvars, pos, d, cands)
        if not cands:
            self.delta[i] = None
            return
        add, rem = set(), set()
        for t in cands:
            now = self._passes(gens, filters, t)
            if now and t not in s:
                add.add(t)
            elif not now and t in s:
                rem.add(t)
        self._apply(i, add, rem)

    def _seek(self, i, gens, filters, nvars, pos, d, cands):
        """Into ``cands``: the tuples of node ``i``'s set, and those the
        generators make now, with the values of a changed input tuple at its
        places ``pos``."""
        ix = self._index(i, pos)
        for u in d[0] | d[1]:
            old = ix.get(u)
            if old:
                cands |= old
            b = [_RQ_FREE] * nvars
            for p, v in zip(pos, u, strict=True):
                b[p] = v
            self._enum(gens, (), b, cands)

    def _passes(self, gens, filters, t):
        sets = self.sets
        for c, pos in gens:
            if _rq_key(t, pos) not in sets[c]:
                return False
        for c, want, pos in filters:
            if not self._holds(c, want, _rq_key(t, pos)):
                return False
        return True

    def _enum(self, gens, filters, b, out):
        """Into ``out``: every tuple extending the partial binding ``b`` that
        all generators hold and the filters let through."""
        best, bound = None, -1
        for g in gens:  # the generator with the most places bound, unbound ones left
            pos = g[1]
            k = sum(1 for p in pos if b[p] is not _RQ_FREE)
            if k < len(pos) and k > bound:
                best, bound = g, k
        if best is None:
            t = tuple(b)
            if self._passes(gens, filters, t):
                out.add(t)
            return
        c, pos = best
        fixed = tuple(j for j, p in enumerate(pos) if b[p] is not _RQ_FREE)
        if fixed:
            rows = self._index(c, fixed).get(tuple([b[pos[j]] for j in fixed]), ())
        else:
            rows = self.sets[c]
        free = [j for j in range(len(pos)) if b[pos[j]] is _RQ_FREE]
        for u in rows:
            for j in free:
                b[pos[j]] = u[j]
            self._enum(gens, filters, b, out)
        for j in free:
            b[pos[j]] = _RQ_FREE

    def seen(self):
        """How many tuples the relations keep (their memory)."""
        return sum(len(s) for s in self.sets)

    seen_nested = seen

    # -- witnesses

    def falsifier(self):
        """As ``_Quant.falsifier``: (value, bits) of the least falsifying value."""
        return _RelView(self, self.wit, {}).falsifier()


class _RelView:
    """A forall of a ``_RelQuant`` under the values of the foralls around it:
    ``result`` and ``falsifier`` as a ``_Quant``'s, for ``_witness``.
    ``wit`` is (variable, body node, its polarity, its variables, {slot: wit})."""

    __slots__ = ("q", "wit", "env")

    def __init__(self, q, wit, env):
        self.q, self.wit, self.env = q, wit, env

    def _values(self):
        var, body, _, names, _ = self.wit
        env = self.env
        at = [(j, env[n]) for j, n in enumerate(names) if n in env]
        me = names.index(var)
        return {t[me] for t in self.q.sets[body] if all(t[j] == v for j, v in at)}

    @property
    def result(self):
        return not self._values()

    def falsifier(self):
        values = self._values()
        if not values:
            return None
        v = min(values, key=_value_order)
        return v, _RelBits(self.q, self.wit[4], {**self.env, self.wit[0]: v})


class _RelBits:
    """The nested foralls of a falsifying binding, by their slots."""

    __slots__ = ("q", "kids", "env")

    def __init__(self, q, kids, env):
        self.q, self.kids, self.env = q, kids, env

    def __getitem__(self, slot):
        return _RelView(self.q, self.kids[slot], self.env)


def _batch_by_stepping(monitor, inputs, time, names):
    """Batch verdicts by stepping a copy of the monitor through each candidate
    (specs whose quantifiers range over every value are not vectorised)."""
    shape = _batch_shape(inputs, names, time)
    arrays = {}
    for key, x in inputs.items():
        if isinstance(x, dict):
            arrays[key] = {v: _np.broadcast_to(_np.asarray(a), shape) for v, a in x.items()}
        else:
            arrays[key] = _np.broadcast_to(_np.asarray(x), shape)
    times = None if time is None else _np.broadcast_to(_np.asarray(time, dtype=float), shape)
    out = None
    for i in range(shape[0]):
        m = monitor.copy()
        for t in range(shape[1]):
            state = {}
            for key, x in arrays.items():
                if isinstance(x, dict):
                    state[key] = {v for v, a in x.items() if a[i, t]}
                else:
                    state[key] = x[i, t].item()
            if times is not None:
                state["time"] = float(times[i, t])
            verdicts = m.step(state)
            if out is None:
                out = {k: _np.zeros(shape, dtype=bool) for k in verdicts
                       if isinstance(verdicts[k], bool)}
            for k in out:
                out[k][i, t] = verdicts[k]
    return out or {}


# ---- batch: arrays of shape (N, T), one row per candidate future


def _batch_shape(inputs, names, time=None):
    """(N, T) from the first 2-D array among the inputs the spec reads, else
    among any inputs, else ``time``."""
    def arrays(keys):
        for key in keys:
            x = inputs.get(key)
            for a in (x.values() if isinstance(x, dict) else (x,)):
                if a is not None and _np.ndim(a) == 2:
                    yield _np.shape(a)
    for shape in arrays(names):
        return shape
    for shape in arrays(list(inputs)):
        return shape
    if time is not None and _np.ndim(time) == 2:
        return _np.shape(time)
    raise MonitorInputError(
        "batch inputs must include at least one (N, T) array"
        + (" among: " + ", ".join(names) if names else ""))


def _batch_bool(inputs, name, shape, readers):
    try:
        x = inputs[name]
    except KeyError:
        raise _missing(name, None, readers) from None
    x = _np.asarray(x)
    if x.dtype != _np.bool_:
        raise MonitorInputError(f"signal '{name}' must be a Boolean array, got {x.dtype}",
                                None, name)
    return _np.broadcast_to(x, shape)


def _batch_num(inputs, name, shape, readers):
    try:
        x = inputs[name]
    except KeyError:
        raise _missing(name, None, readers) from None
    x = _np.asarray(x)
    if x.dtype.kind != "f" or x.shape != shape:
        if x.dtype == _np.bool_ or x.dtype.kind not in "iuf":
            raise MonitorInputError(f"signal '{name}' must be a numeric array, got {x.dtype}",
                                    None, name)
        x = _np.broadcast_to(x.astype(float, copy=False), shape)
    if _np.isnan(x).any():
        raise MonitorInputError(f"signal '{name}' has NaN", None, name)
    return x


def _batch_pred(inputs, name, value, shape, zeros):
    table = inputs.get(name)
    if table is None:
        return zeros
    if not isinstance(table, dict):
        raise MonitorInputError(
            f"predicate '{name}' must be given a dict from values to Boolean arrays", None, name)
    x = table.get(value)
    if x is None:
        return zeros
    if x.__class__ is _np.ndarray and x.dtype == _np.bool_ and x.shape == shape:
        return x
    x = _np.asarray(x)
    if x.dtype != _np.bool_:
        raise MonitorInputError(
            f"predicate '{name}({value})' must be a Boolean array, got {x.dtype}", None, name)
    return _np.broadcast_to(x, shape)


def _batch_div(a, b, where):
    if _np.any(_np.asarray(b) == 0):
        raise MonitorInputError(f"division by zero in {where}")
    return a / b


def _batch_clock(start, shape, time, last):
    """Clock values (N, T): step indices from ``start``, or the given times."""
    if time is None:
        return _np.broadcast_to(_np.arange(start, start + shape[1], dtype=float), shape)
    t = _np.broadcast_to(_np.asarray(time, dtype=float), shape)
    if _np.isnan(t).any():
        raise MonitorInputError("batch time has NaN", None, "time")
    if shape[1] > 1 and not (_np.diff(t, axis=1) > 0).all():
        raise MonitorInputError("batch time must increase strictly along each row",
                                None, "time")
    if last is not None and not (t[:, 0] > last).all():
        raise MonitorInputError(f"batch time must start after the last step's time {last!r}",
                                None, "time")
    return t


def _b_prev(a, s0):
    out = _np.empty(a.shape, dtype=bool)
    out[:, 0] = s0
    out[:, 1:] = a[:, :-1]
    return out


# Counting with cumsum is several times faster than the logical accumulates.


def _b_once(a, s0):
    if s0:
        return _np.ones(a.shape, dtype=bool)
    return _np.cumsum(a, axis=1, dtype=_np.int32) > 0


def _b_hist(a, s0):
    if not s0:
        return _np.zeros(a.shape, dtype=bool)
    return _np.cumsum(~a, axis=1, dtype=_np.int32) == 0


def _b_once_steps(b, hi, start, history):
    """``once[0:hi] b`` counting steps: some b in the last hi + 1 steps."""
    k = int(hi)
    count = _np.cumsum(b, axis=1, dtype=_np.int32)
    out = count > 0
    out[:, k + 1:] = count[:, k + 1:] > count[:, :-k - 1]
    if history:  # the newest past candidate, at an absolute step index
        live = int(max(history)) + k - start + 1
        if live > 0:
            out[:, :live] = True
    return out


def _last_index(mask, none):
    idx = _np.arange(mask.shape[1])
    return _np.maximum.accumulate(_np.where(mask, idx, none), axis=1)


def _b_since(a, b, s0):
    # The latest event decides. Step j scores 2j+3 where b holds (a need not
    # hold there), 2j+2 where only a fails, 0 for neither; odd is true, and 0
    # (no event yet) leaves the state before the batch.
    t2 = _np.arange(2, 2 * b.shape[1] + 2, 2, dtype=_np.int32)
    last = _np.maximum.accumulate(t2 * (~a | b) + b, axis=1)
    out = (last & 1) != 0
    if s0:
        out |= last == 0
    return out


def _b_since_window(a, b, clock, lo, hi, history, steps=None):
    """Bounded since over a batch: ``history`` are the clock values of the
    past candidates still live in the scalar state. A candidate is a step j
    with ``b`` and ``a`` at every step after it (j >= the last failure of a).
    ``steps`` is the first step's index when the clock counts steps."""
    shape = b.shape
    if a is None and lo == 0 and hi is not None and steps is not None:
        return _b_once_steps(b, hi, steps, history)
    # ``a`` None is true throughout (once, historically): nothing fails.
    fail = -1 if a is None else _last_index(~a, -1)  # (N, T)
    rows = _np.arange(shape[0])[:, None]
    if hi is not None and lo == 0:  # the newest candidate decides
        newest = _last_index(b, -1)
        live = (newest >= 0) & (newest >= fail)
        age = clock - clock[rows, _np.maximum(newest, 0)]
        out = live & (age <= hi)
        if history:
            out |= (fail == -1) & (clock - max(history) <= hi)
        return out
    if hi is None:  # the oldest candidate decides
        t = shape[1]
        idx = _np.where(b, _np.arange(t), t)
        next_b = _np.minimum.accumulate(idx[:, ::-1], axis=1)[:, ::-1]  # first b at or after
        oldest = next_b[rows, _np.maximum(fail, 0)]
        live = oldest <= _np.arange(t)
        age = clock - clock[rows, _np.minimum(oldest, t - 1)]
        out = live & (age >= lo)
        if history:
            out |= (fail == -1) & (clock - min(history) >= lo)
        return out
    t = shape[1]
    if a is None:
        fail = _np.full(shape, -1)
    j = _np.arange(t)
    dist = clock[:, :, None] - clock[:, None, :]  # (N, T, T): dist[n, i, j] = c_i - c_j
    ok = (j[None, None, :] <= j[None, :, None]) & (j[None, None, :] >= fail[:, :, None])
    ok &= b[:, None, :] & (dist >= lo)
    if hi is not None:
        ok &= dist <= hi
    out = ok.any(axis=2)
    if history:
        h = _np.asarray(history, dtype=float)
        age = clock[:, :, None] - h[None, None, :]
        live = age >= lo
        if hi is not None:
            live &= age <= hi
        out |= live.any(axis=2) & (fail == -1)
    return out


def _first_false(v):
    bad = ~v
    return _np.where(bad.any(axis=1), bad.argmax(axis=1), -1)


# ---- run_columns: one trace as (1, T) rows, the state carried from chunk to chunk


def _columns_rows(columns, time, length):
    """Columns (T,) -> batch inputs (1, T), time (1, T) or None, and (1, T)."""
    if not isinstance(columns, dict):
        raise MonitorInputError("run_columns takes a dict of columns")
    sizes = set() if length is None else {int(length)}

    def row(x, name):
        x = _np.asarray(x)
        if x.ndim != 1:
            raise MonitorInputError(f"column '{name}' must be one-dimensional", None, name)
        sizes.add(len(x))
        return x.reshape(1, -1)

    inputs = {}
    for key, x in columns.items():
        if isinstance(x, dict):
            inputs[key] = {v: row(a, key) for v, a in x.items()}
        else:
            inputs[key] = row(x, key)
    if time is not None:
        time = row(_np.asarray(time, dtype=float), "time")
    if len(sizes) != 1:
        raise MonitorInputError("run_columns needs columns of one length"
                                + (" (or length=)" if not sizes else f", got {sorted(sizes)}"))
    return inputs, time, (1, sizes.pop())


def _last_value(x):
    return bool(x[0, -1])


def _first_false_from(start, v):
    bad = ~v[0]
    i = int(bad.argmax())
    return start + i if bad[i] else -1


def _verdict_row(v, shape):
    """A root's verdicts over the T steps of a (1, T) batch, as a bool array (T,)."""
    return _np.broadcast_to(_np.asarray(v, dtype=bool), shape)[0]


def _last_fail(a):
    """The last step of the row at which ``a`` fails, -1 if none (``a`` None
    is true throughout)."""
    if a is None:
        return -1
    nz = _np.flatnonzero(~a[0])
    return int(nz[-1]) if len(nz) else -1


def _clock_value(clock, j, start):
    """The clock at step j as the scalar code keeps it: the step index (an int)
    when counting steps (``start`` is the row's first step), else the time."""
    return start + int(j) if start is not None else float(clock[0, j])


def _c_oldest_state(a, b, clock, s, start):
    """The state of ``a since[lo:] b`` after the row: the clock of the oldest
    ``b`` since the last failure of ``a`` (the failing step included), or the
    state before the row if ``a`` never fails in it and it had one."""
    f = _last_fail(a)
    if f < 0 and s is not None:
        return s
    hits = _np.flatnonzero(b[0, max(f, 0):])
    return _clock_value(clock, max(f, 0) + hits[0], start) if len(hits) else None


def _c_newest_state(a, b, clock, s, start):
    """The state of ``a since[0:hi] b`` after the row: the scalar code sets it
    to the clock where ``b`` holds, else to -inf where ``a`` fails; the last
    such step decides, and with none the state is unchanged."""
    events = b[0] if a is None else (b[0] | ~a[0])
    nz = _np.flatnonzero(events)
    if not len(nz):
        return s
    j = int(nz[-1])
    return _clock_value(clock, j, start) if b[0, j] else -_math.inf


def _c_window_state(a, b, clock, window, start):
    """The candidates of ``a since[lo:hi] b`` (``_Window``) after the row. The
    scalar code drops a candidate once it is older than ``hi`` or a newer one
    is eligible (at least ``lo`` old); both only become more true as the clock
    grows, so applying them once at the last step to every candidate since the
    last failure of ``a`` leaves the same candidates as applying them at every
    step."""
    f = _last_fail(a)
    c_end = clock[0, -1]
    values = list(window.cands) if f < 0 else []
    js = max(f, 0) + _np.flatnonzero(b[0, max(f, 0):])
    js = js[c_end - clock[0, js] <= window.hi]
    values = [x for x in values if c_end - x <= window.hi]
    values += [_clock_value(clock, j, start) for j in js]
    eligible = [i for i, x in enumerate(values) if c_end - x >= window.lo]
    return _deque(values[eligible[-1]:] if eligible else values)


def _c_first_within(c, hi):
    """For each step i of the clock row c, the first j with c[i] - c[j] <= hi
    (exactly as the scalar code subtracts; searchsorted only starts the search)."""
    i = _np.arange(len(c))
    j = _np.minimum(_np.searchsorted(c, c - hi, "left"), i)
    while True:
        m = (j > 0) & (c - c[_np.maximum(j - 1, 0)] <= hi)
        if not m.any():
            break
        j[m] -= 1
    while True:
        m = c - c[j] > hi
        if not m.any():
            return j
        j[m] += 1


def _c_last_beyond(c, lo):
    """For each step i, the last j <= i with c[i] - c[j] >= lo, or -1."""
    i = _np.arange(len(c))
    j = _np.minimum(_np.searchsorted(c, c - lo, "right") - 1, i)
    while True:
        m = (j < i) & (c - c[_np.minimum(j + 1, i)] >= lo)
        if not m.any():
            break
        j[m] += 1
    while True:
        m = (j >= 0) & (c - c[_np.maximum(j, 0)] < lo)
        if not m.any():
            return j
        j[m] -= 1


def _c_since_window(a, b, clock, lo, hi, history):
    """``a since[lo:hi] b`` (0 < lo <= hi < inf) over one row in O(T log T):
    some step j since the last failure of ``a`` (the failing step included)
    where ``b`` held, lo <= c_i - c_j <= hi; ``history`` are the candidates
    from before the row, live while ``a`` has not failed in it."""
    c, bb = clock[0], b[0]
    t = len(c)
    fail = _np.full(t, -1) if a is None else _last_index(~a, -1)[0]
    first = _np.maximum(_c_first_within(c, hi), fail)
    last = _c_last_beyond(c, lo)
    count = _np.concatenate(([0], _np.cumsum(bb, dtype=_np.int64)))
    out = (last >= first) & (count[last + 1] - count[first] > 0)
    if history:
        age = c[:, None] - _np.asarray(history, dtype=float)[None, :]
        out |= ((age >= lo) & (age <= hi)).any(axis=1) & (fail == -1)
    return out[None, :]



# ---- robustness (modules compiled with robustness=True): signed distances to a verdict change

_INF = _math.inf
_NINF = -_math.inf


class _RWindow:
    """The robustness of ``a since[lo:hi] b`` (once: ``a`` +inf) over a bounded window or one
    with ``lo`` > 0: the candidates (clock, value) still able to count, oldest first, where a
    value is min(rho_b at the candidate, rho_a at every step after it). Dropped: a candidate
    too old (beyond ``hi``), one at -inf, and an eligible one (at least ``lo`` old) whose
    value a younger eligible one reaches: the younger stays eligible at least as long (an
    older one expires first) and every later step caps both values alike. With no upper
    bound an eligible candidate never expires, so one eligible candidate (the greatest) is
    kept. The candidates are tuples: a copy shares them."""

    __slots__ = ("lo", "hi", "cands")

    def __init__(self, lo, hi):
        self.lo = lo
        self.hi = hi
        self.cands = ()

    def update(self, c, a, b):
        lo, hi = self.lo, self.hi
        cands = []
        if a > _NINF:
            for cj, v in self.cands:
                if hi is None or c - cj <= hi:
                    cands.append((cj, v if v < a else a))
        if b > _NINF:
            cands.append((c, b))
        kept = []
        best = _NINF
        for e in cands:
            if c - e[0] >= lo:  # eligible ones come first: the clock increases
                v = e[1]
                if v > best:
                    best = v
                while kept and kept[-1][1] <= v:
                    kept.pop()
                if hi is None and kept:
                    continue
            kept.append(e)
        self.cands = tuple(kept)
        return best

    def copy(self):
        w = _RWindow(self.lo, self.hi)
        w.cands = self.cands
        return w


def _monitor_robustness(values, properties, missions, name):
    """Property ``name``'s robustness at the last step, from the monitor's tuple of values."""
    if name in properties:
        if values is None:
            raise MonitorInputError(f"no robustness of '{name}' yet: the monitor has seen no step")
        return values[properties.index(name)]
    if name in missions:
        raise MonitorInputError(f"'{name}' is a mission: missions have no robustness")
    raise MonitorInputError(f"no property named {name!r} (the spec has: "
                            f"{', '.join(properties) or 'none'})")


def _no_robustness():
    return MonitorInputError("this module was compiled without robustness: compile the spec "
                             "with robustness=True (rvspec compile --robustness)")


def _rb_bool(v, shape):
    """A Boolean batch value as robustness: +inf where true, -inf where false."""
    return _np.broadcast_to(_np.where(v, _INF, _NINF), shape)


def _rb_prev(a, s0):
    out = _np.empty(a.shape)
    out[:, 0] = s0
    out[:, 1:] = a[:, :-1]
    return out


def _rb_once(a, s0):
    return _np.maximum(_np.maximum.accumulate(a, axis=1), s0)


def _rb_hist(a, s0):
    return _np.minimum(_np.minimum.accumulate(a, axis=1), s0)


def _rb_since(a, b, s0):
    """s_i = max(b_i, min(a_i, s_(i-1))), s_(-1) = s0: a loop over the T steps."""
    out = _np.empty(b.shape)
    s = _np.full(b.shape[0], s0)
    for i in range(b.shape[1]):
        s = _np.maximum(b[:, i], _np.minimum(a[:, i], s))
        out[:, i] = s
    return out


def _rb_window(a, b, clock, lo, hi, history, steps=None):
    """``_RWindow`` over a batch (``a`` None: +inf throughout), from its candidates
    ``history``: per step, every candidate's value capped by ``a`` and the eligible
    ones' max, all rows at once. ``steps`` (the first step's index) says the clock counts
    steps: the same on every row, so the eligible candidates are one run of columns."""
    n, t = b.shape
    h = len(history)
    values = _np.full((n, h + t), _NINF)
    if h:
        values[:, :h] = _np.asarray([v for _, v in history], dtype=float)
    out = _np.empty((n, t))
    if steps is not None:
        row = _np.concatenate([_np.asarray([c for c, _ in history], dtype=float), clock[0]])
        for i in range(t):
            m = h + i
            if a is not None and m:
                _np.minimum(values[:, :m], a[:, i:i + 1], out=values[:, :m])
            values[:, m] = b[:, i]
            age = row[m] - row[:m + 1]  # decreasing along the row
            first = int(_np.searchsorted(-age, -hi, "left")) if hi is not None else 0
            last = int(_np.searchsorted(-age, -lo, "right"))  # one past the last age >= lo
            out[:, i] = values[:, first:last].max(axis=1) if first < last else _NINF
        return out
    clocks = _np.empty((n, h + t))
    if h:
        clocks[:, :h] = _np.asarray([c for c, _ in history], dtype=float)
    clocks[:, h:] = clock
    for i in range(t):
        m = h + i
        if a is not None and m:
            _np.minimum(values[:, :m], a[:, i:i + 1], out=values[:, :m])
        values[:, m] = b[:, i]
        age = clock[:, i:i + 1] - clocks[:, :m + 1]
        ok = age >= lo
        if hi is not None:
            ok &= age <= hi
        out[:, i] = _np.where(ok, values[:, :m + 1], _NINF).max(axis=1)
    return out

# ---------------------------------------------------------------- explanations
# Proof trees of verdicts (Monitor.explain; rvspec check --explain through
# rvspec/codegen/explain.py). A formula is a tree of tuples (kind, index, text,
# location, a, b, c): see rvspec/codegen/explain.py ``encode``. The proof rules
# are the ``_xp_*`` functions, one per operator; a module carries those of the
# operators its properties use (its ``_XP_RULES``). They are checked by the
# independent rules of rvspec/semantics/explain.py.


class _XpFresh:
    """A value seen nowhere in the trace or the spec (one per nesting level)."""

    def __init__(self, k):
        self.k = k

    def __repr__(self):
        return f"<any other value {self.k}>" if self.k else "<any other value>"


def _xp_lookback(f):
    """How many steps before i the value of ``f`` at i depends on (inf: all)."""
    kind = f[0]
    if kind == "prev":
        return 1 + _xp_lookback(f[4])
    if kind in ("once", "hist", "since"):
        iv = f[5] if kind != "since" else f[6]
        reach = _math.inf if iv is None or iv[1] is None or iv[2] != "steps" else iv[1]
        inner = max(_xp_lookback(f[4]), _xp_lookback(f[5])) if kind == "since" \
            else _xp_lookback(f[4])
        return reach + inner
    if kind in ("forall", "exists") and f[5] is None:
        return _math.inf
    return max((_xp_lookback(c) for c in _xp_children(f)), default=0)


def _xp_children(f):
    kind = f[0]
    if kind in ("not", "prev", "once", "hist"):
        return (f[4],)
    if kind in ("and", "or"):
        return f[4]
    if kind in ("implies", "iff", "since"):
        return (f[4], f[5])
    if kind in ("forall", "exists"):
        return (f[6],)
    return ()


def _xp_plain(v):
    """A trace value as JSON holds it (numpy scalars as Python numbers)."""
    return v.item() if hasattr(v, "item") and not isinstance(v, (list, tuple)) else v


def _xp_shown(v):
    return {"fresh": v.k} if isinstance(v, _XpFresh) else v


def _xp_bind(env, var, v):
    return tuple(sorted({**dict(env), var: v}.items(), key=lambda kv: kv[0]))


def _xp_num(x, state, read):
    kind = x[0]
    if kind == "num":
        return x[1]
    if kind == "sig":
        read[x[1]] = _xp_plain(state[x[1]])
        return float(state[x[1]])
    if kind == "neg":
        return -_xp_num(x[1], state, read)
    if kind == "abs":
        return abs(_xp_num(x[1], state, read))
    u, v = _xp_num(x[2], state, read), _xp_num(x[3], state, read)
    op = x[1]
    if op == "/":
        return u / v if v else (_math.inf if u > 0 else -_math.inf if u < 0 else _math.nan)
    return u + v if op == "+" else u - v if op == "-" else u * v


def _xp_atom(f, state, env):
    """An atom's value in one step, and the values it read there."""
    kind = f[0]
    if kind == "const":
        return f[4], {}
    if kind == "signal":
        return bool(state[f[4]]), {f[4]: _xp_plain(state[f[4]])}
    if kind == "pred":
        vals = tuple(env[t[1]] if t[0] == "v" else t[1] for t in f[5])
        have = state.get(f[4], ())
        key = vals[0] if len(vals) == 1 else vals
        shown = sorted((list(x) if isinstance(x, tuple) else x for x in have), key=repr)
        return key in set(have), {f[4]: shown, "args": [_xp_shown(v) for v in vals]}
    if kind == "tcmp":
        a, b = (env[t[1]] if t[0] == "v" else t[1] for t in (f[5], f[6]))
        return (a == b) == (f[4] == "=="), {"left": _xp_shown(a), "right": _xp_shown(b)}
    read = {}
    x, y = _xp_num(f[5], state, read), _xp_num(f[6], state, read)
    op = f[4]
    ok = (x < y if op == "<" else x <= y if op == "<=" else x > y if op == ">" else
          x >= y if op == ">=" else x == y if op == "==" else x != y)
    return ok, read


class _Explainer:
    """Values of every subformula of one formula over a stretch of the trace
    (``states[k]`` is step ``base + k``, ``lines[k]`` its trace line), and proofs
    of its value at a step, by the ``rules`` {kind: rule}."""

    def __init__(self, formula, states, lines=None, base=0, rules=None, time_key="time"):
        self.formula, self.states, self.base = formula, list(states), base
        self.lines = list(lines) if lines is not None else [None] * len(self.states)
        self.rules = rules or {}
        self.time_key = time_key
        self.memo = {}
        self.frees = {}
        consts, depth = set(), [0]

        def walk(f, d):
            kind = f[0]
            if kind == "pred":
                consts.update(t[1] for t in f[5] if t[0] == "c")
            elif kind == "tcmp":
                consts.update(t[1] for t in (f[5], f[6]) if t[0] == "c")
            if kind in ("forall", "exists") and f[5] is None:
                d += 1
                depth[0] = max(depth[0], d)
            elif kind in ("forall", "exists"):
                consts.update(f[5])  # a domain's values are the spec's
            free = set()
            if kind == "pred":
                free = {t[1] for t in f[5] if t[0] == "v"}
            elif kind == "tcmp":
                free = {t[1] for t in (f[5], f[6]) if t[0] == "v"}
            for c in _xp_children(f):
                free |= walk(c, d)
            if kind in ("forall", "exists"):
                free.discard(f[4])
            self.frees[f[1]] = frozenset(free)
            return free

        walk(formula, 0)
        first = dict.fromkeys(consts, -1)
        for k, state in enumerate(self.states):
            for v in state.values():
                if isinstance(v, (set, frozenset, list, tuple)):
                    for x in v:
                        for y in (x if isinstance(x, tuple) else (x,)):
                            first.setdefault(y, k)
        self.first_seen = first
        self.universe = sorted(first, key=lambda v: (not isinstance(v, int), repr(v))) + [
            _XpFresh(k) for k in range(depth[0])]

    def universe_at(self, k):
        """The values seen up to index k, the spec's constants, and the fresh ones."""
        return [v for v in self.universe if isinstance(v, _XpFresh) or self.first_seen[v] <= k]

    def values(self, f, env=()):
        """``f``'s value at every index of the stretch, under ``env``."""
        free = self.frees[f[1]]
        e = tuple(kv for kv in env if kv[0] in free)
        key = (f[1], e)
        known = self.memo.get(key)
        if known is None:
            known = self.memo[key] = self._values(f, e)
        return known

    def _values(self, f, e):
        n, kind = len(self.states), f[0]
        if kind in ("const", "signal", "pred", "cmp", "tcmp"):
            env = dict(e)
            return [_xp_atom(f, s, env)[0] for s in self.states]
        if kind == "not":
            return [not x for x in self.values(f[4], e)]
        if kind in ("and", "or"):
            cols = [self.values(x, e) for x in f[4]]
            join = all if kind == "and" else any
            return [join(c[k] for c in cols) for k in range(n)]
        if kind in ("implies", "iff"):
            a, b = self.values(f[4], e), self.values(f[5], e)
            return [(not x or y) if kind == "implies" else x == y
                    for x, y in zip(a, b, strict=True)]
        if kind == "prev":
            return [False] + self.values(f[4], e)[:-1]
        if kind in ("once", "hist"):
            va, iv = self.values(f[4], e), f[5]
            once = kind == "once"
            if iv is None:  # a running or / and
                out, acc = [], not once
                for x in va:
                    acc = (acc or x) if once else (acc and x)
                    out.append(acc)
                return out
            join = any if once else all
            return [join(va[j] for j in self.window(iv, k)) for k in range(n)]
        if kind == "since":
            va, vb, iv = self.values(f[4], e), self.values(f[5], e), f[6]
            out, acc, last_fail = [], False, -1
            for k in range(n):
                if iv is None:
                    acc = vb[k] or (va[k] and acc)
                    out.append(acc)
                    continue
                if not va[k]:
                    last_fail = k
                out.append(any(vb[j] for j in self.window(iv, k) if j >= last_fail))
            return out
        cols = [self.values(f[6], _xp_bind(e, f[4], v)) for v in self.domain(f, n - 1)]
        join = all if kind == "forall" else any
        return [join(c[k] for c in cols) for k in range(n)]

    def domain(self, f, k):
        return list(f[5]) if f[5] is not None else self.universe_at(k)

    def window(self, iv, k):
        """The indices j <= k inside the interval seen from k, latest first."""
        if iv is None:
            return list(range(k, -1, -1))
        lo, hi, unit = iv
        hi = _math.inf if hi is None else hi
        out = []
        for j in range(k, -1, -1):
            if unit == "steps":
                d = k - j
            else:
                d = float(self.states[k][self.time_key]) - float(self.states[j][self.time_key])
            if d > hi:
                break
            if d >= lo:
                out.append(j)
        return out

    def prove(self, step):
        """A proof of the formula's value at ``step`` (counted from the trace's start)."""
        return self.proof(self.formula, step - self.base, ())

    def proof(self, f, k, env):
        value = self.values(f, env)[k]
        out = {"formula": f[2], "location": f[3], "step": self.base + k, "value": value,
               "line": self.lines[k], "_index": f[1], "_env": env}
        rule = self.rules.get(f[0])
        if rule is None:
            out.update(atom=True, values=_xp_atom(f, self.states[k], dict(env))[1])
        else:
            rule(self, f, k, env, value, out)
        return out


def _xp_not(ex, f, k, env, value, out):
    out["children"] = [ex.proof(f[4], k, env)]


def _xp_and(ex, f, k, env, value, out):
    if value:
        out["children"] = [ex.proof(x, k, env) for x in f[4]]
    else:
        x = next(x for x in f[4] if not ex.values(x, env)[k])
        out["children"] = [ex.proof(x, k, env)]


def _xp_or(ex, f, k, env, value, out):
    if value:
        x = next(x for x in f[4] if ex.values(x, env)[k])
        out["children"] = [ex.proof(x, k, env)]
    else:
        out["children"] = [ex.proof(x, k, env) for x in f[4]]


def _xp_implies(ex, f, k, env, value, out):
    left_false = not ex.values(f[4], env)[k]
    if value:
        out["children"] = [ex.proof(f[4] if left_false else f[5], k, env)]
    else:
        out["children"] = [ex.proof(f[4], k, env), ex.proof(f[5], k, env)]


def _xp_iff(ex, f, k, env, value, out):
    out["children"] = [ex.proof(f[4], k, env), ex.proof(f[5], k, env)]


def _xp_prev(ex, f, k, env, value, out):
    if k + ex.base == 0:
        out["children"], out["note"] = [], "step 0 has no previous step"
    else:
        out["children"] = [ex.proof(f[4], k - 1, env)]


def _xp_once(ex, f, k, env, value, out):
    va, window = ex.values(f[4], env), ex.window(f[5], k)
    if value:  # the latest step of the window where the operand holds
        out["children"] = [ex.proof(f[4], next(j for j in window if va[j]), env)]
    else:  # the operand false at every step of the window
        out["children"] = [ex.proof(f[4], j, env) for j in reversed(window)]
        if not window:
            out["note"] = "no step lies in the window"


def _xp_hist(ex, f, k, env, value, out):
    va, window = ex.values(f[4], env), ex.window(f[5], k)
    if value:
        out["children"] = [ex.proof(f[4], j, env) for j in reversed(window)]
        if not window:
            out["note"] = "no step lies in the window"
    else:
        out["children"] = [ex.proof(f[4], next(j for j in window if not va[j]), env)]


def _xp_since(ex, f, k, env, value, out):
    va, vb, window = ex.values(f[4], env), ex.values(f[5], env), ex.window(f[6], k)
    fail = next((m for m in range(k, -1, -1) if not va[m]), None)  # the left's last failure
    if value:  # the latest j with the right operand, and the left on (j, k]
        j = next(j for j in window if vb[j] and (fail is None or j >= fail))
        out["children"] = [ex.proof(f[5], j, env)] + [
            ex.proof(f[4], m, env) for m in range(j + 1, k + 1)]
        return
    # false: the right operand fails at every step of the window from the left's last
    # failure on, and that failure (cited when the window reaches before it) covers the rest
    children = []
    if fail is not None and any(j < fail for j in window):
        children.append(ex.proof(f[4], fail, env))
    children += [ex.proof(f[5], j, env) for j in reversed(window) if fail is None or j >= fail]
    out["children"] = children
    if not window:
        out["note"] = "no step lies in the window"


def _xp_quantifier(ex, f, k, env, value, out):
    values = ex.domain(f, k)
    decisive = (f[0] == "forall") != value  # forall false, exists true: one binding

    def child(v):
        c = ex.proof(f[6], k, _xp_bind(env, f[4], v))
        c["binding"] = {f[4]: _xp_shown(v)}
        return c

    if decisive:
        v = next(v for v in values if ex.values(f[6], _xp_bind(env, f[4], v))[k] == value)
        out["children"] = [child(v)]
    else:
        out["children"] = [child(v) for v in values]
        if f[5] is None:
            out["note"] = (f"{'true' if value else 'false'} for every value seen so far "
                           "and for any other value")


def _xp_public(proof):
    """A proof without its links to the formula's tree (for JSON and text)."""
    out = {k: v for k, v in proof.items() if not k.startswith("_") and k != "children"}
    if "children" in proof:
        out["children"] = [_xp_public(c) for c in proof["children"]]
    return out


def _xp_mission_runs(first, follow, values, upto):
    """A mission's runs over steps 0..``upto`` of its atoms' ``values`` (one list per
    position): (the first step at which no run is alive, or None; the positions that
    could come next at that step, or after ``upto``). A run is alive after step k at
    position p when p could come next (the first positions at step 0, else those
    following a position alive after k-1) and p's atom holds at k."""
    live = set()
    for k in range(upto + 1):
        nexts = set(first) if k == 0 else set().union(*(follow[p] for p in live))
        live = {p for p in nexts if values[p][k]}
        if not live:
            return k, nexts
    return None, set().union(*(follow[p] for p in live))


def _xp_mission_proof(name, location, step, line, children):
    """The root of a proof that mission ``name`` dies at ``step``: ``children`` are the
    proofs that each atom that could come next is false there."""
    return {"formula": f"mission {name}", "location": location, "step": step,
            "value": False, "line": line,
            "note": "no run goes on: every atom that could come next is false",
            "children": children}


def _monitor_explain_mission(history, steps, mission, rules, name):
    """Monitor.explain for a mission: the proof of its death from the steps kept
    (every step since the start: a run's life depends on the whole history)."""
    atoms, first, follow, location = mission
    if steps > len(history):
        return {"unavailable": f"mission {name}'s runs depend on every step since the "
                f"start, more than the {len(history)} kept"}
    states = list(history)
    explainers = [_Explainer(a, states, rules=rules) for a in atoms]
    values = [ex.values(ex.formula) for ex in explainers]
    died, nexts = _xp_mission_runs(first, follow, values, steps - 1)
    if died is None:
        return {"unavailable": f"mission {name} is alive at step {steps - 1}: only a "
                "mission's death is explained"}
    return _xp_public(_xp_mission_proof(
        name, location, died, None, [explainers[p].prove(died) for p in sorted(nexts)]))


def _monitor_explain(history, steps, formulas, rules, name, missions=None):
    """Monitor.explain: the proof of property ``name``'s verdict at the last step, from
    the last ``len(history)`` steps kept (``steps``: all the monitor has seen); for a
    mission, the proof of its death."""
    mission = missions.get(name) if missions else None
    if mission is None and name not in formulas:
        raise KeyError(f"no property or mission named {name!r}")
    if steps == 0:
        raise ValueError("explain needs a step first")
    if mission is not None:
        return _monitor_explain_mission(history, steps, mission, rules, name)
    f = formulas[name]
    need = _xp_lookback(f)
    span = steps if need == _math.inf else min(steps, int(need) + 1)
    if span > len(history):
        return {"unavailable": f"the verdict at step {steps - 1} depends on more than the "
                f"{len(history)} steps kept"}
    states = list(history)[-span:]
    return _xp_public(_Explainer(f, states, base=steps - span, rules=rules).prove(steps - 1))


# --- rvspec runtime ends ---


MARK_BEGIN = "# --- rvspec runtime begins ---"
MARK_END = "# --- rvspec runtime ends ---"


_UNITS = []  # filled once by _units()


def _units():
    """The runtime as top-level definitions, in file order: (names it defines, runtime names
    it reads, its text with the comments above it), and a pattern finding runtime names."""
    if _UNITS:
        return _UNITS[0]
    import ast
    import inspect
    import re
    import sys

    text = inspect.getsource(sys.modules[__name__])
    begin = text.index(MARK_BEGIN) + len(MARK_BEGIN)
    end = text.index(MARK_END)
    body = text[begin:end]
    tree = ast.parse(body)
    lines = body.split("\n")
    defined = []
    for node in tree.body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            names = {a.asname or a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.FunctionDef | ast.ClassDef):
            names = {node.name}
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names = {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
        else:  # pragma: no cover - the runtime holds definitions only
            raise TypeError(f"runtime line {node.lineno}: not a definition")
        defined.append((node, frozenset(names)))
    every = frozenset().union(*(names for _, names in defined))
    units = []
    start = 0  # each unit takes the blank and comment lines above it
    for node, names in defined:
        reads = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} & every
        stop = node.end_lineno
        units.append((names, frozenset(reads - names), "\n".join(lines[start:stop])))
        start = stop
    pattern = re.compile(r"\b(?:" + "|".join(sorted(map(re.escape, every), key=len, reverse=True)) + r")\b")
    _UNITS.append((units, pattern))
    return _UNITS[0]


def runtime_source(generated: str | None = None) -> str:
    """The runtime text for a module whose generated code is `generated`: the definitions it
    names and those they need, in file order (the whole runtime when `generated` is None).
    `MonitorInputError` is always there: it is the module's error type, caught by callers."""
    units, pattern = _units()
    if generated is None:
        needed = None
    else:
        needed = set(pattern.findall(generated)) | {"MonitorInputError"}
        by_name = {n: reads for names, reads, _ in units for n in names}
        todo = list(needed)
        while todo:
            for n in by_name[todo.pop()]:
                if n not in needed:
                    needed.add(n)
                    todo.append(n)
    parts = [MARK_BEGIN]
    parts += [text for names, _, text in units if needed is None or names & needed]
    return "\n".join(parts).rstrip("\n") + "\n\n" + MARK_END + "\n"


_ = _math  # kept for generated code (abs, inf)
