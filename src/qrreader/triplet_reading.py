"""A pass's triplets read in order: best first, until the failures or the ZBar budget run out; after the first
failure the best ones whose timing patterns count a valid size go first (reader.py runs it once a pass)."""
from __future__ import annotations

from .frame import Frame, PassState
from .guesses import UNCOUNTED, read_triplet, timing_count
from .tracking import RETRY, Miss, known_miss, relocate_by

TIMING_RANK = 40    # after a pass's first failure, the best this many triplets whose timing patterns count go first


def read_triplets(frame: Frame, ps: PassState, triplets, max_failures: int) -> None:
    """Each triplet's code, best first, until the failures or the budget run out. After the first
    failure, the triplets among the best TIMING_RANK whose timing patterns count a valid size go first
    (a code's own finders have them between them, texture's rarely: high_version photos, docs/tuning.md);
    each is counted on its turn, and one that does not count waits for the end of that head."""
    found = frame.found
    found_before, failures = len(found), 0
    sizes = {}                   # head index -> the size its timing patterns counted (None: none)
    ranking, deferred = False, []

    def order():
        """Indices in reading order, without knowing how many there are: the head's deferred ones
        after the head (or at the end); triplets is gap-tested only as far as this is read."""
        k = 0
        while True:
            if k == TIMING_RANK:
                yield from deferred
                deferred.clear()
            try:
                triplets[k]
            except IndexError:
                break
            yield k
            k += 1
        yield from deferred

    for k in order():
        t = triplets[k]
        if frame.budget.spent or failures >= max_failures + 2 * (len(found) - found_before) \
                or frame.budget.past_deadline():
            break   # a scene that yields codes (a sheet of them) earns more tries
        if {t.tl, t.tr, t.bl} & ps.used:
            continue   # a finder inside a code read (this pass; earlier passes' were dropped)
        if ps.tracked is not None and ps.tracked[[t.tl, t.tr, t.bl]].max() >= 0:
            relocate_by(frame, ps, t)
            continue   # a finder inside a tracked code: no code of its own to read
        if ranking and k < TIMING_RANK and k not in sizes:
            sizes[k] = timing_count(frame.grey, ps.fp, t, ps.scale)
            if sizes[k] is None:
                deferred.append(k)
                continue
        if frame.misses is not None:
            # a stream (options.track): the last frame's failures count as failures again, tried every RETRY-th frame
            centres = ps.centres[[t.tl, t.tr, t.bl]]
            module = float(ps.fp.module[t.tl]) * ps.scale
            miss = known_miss(frame.misses, centres, module)
            if miss is not None and miss.skipped < RETRY - 1:
                frame.missed.append(Miss(centres, module, miss.skipped + 1))
                frame.stats.rejected["tracked: failed before"] += 1
                failures += 1
                ranking = True
                continue
        code = read_triplet(frame, ps.dark, ps.fp, t, ps.scale, sizes.get(k, UNCOUNTED))
        if code is None:
            failures += 1
            frame.stats.failures += 1
            ranking = True
            if frame.misses is not None and not frame.budget.spent:     # tried to the end, not cut short
                frame.missed.append(Miss(centres, module))
            continue
        frame.accept(code, ps)
