"""The elimination chain that makes the banded preconditioner exact on a train (numpy, once a run).

A car's bogie couples its two wheels (primary suspension), and its body couples its two bogies,
so the wheels of a vehicle are coupled through its sprung bodies: the block Gauss–Seidel
preconditioner (design.md §6) leaves those wheel–wheel terms to the CG iterations, two a step.
An exact LDLᵀ of the whole step's matrix needs no iterations, and it stays cheap if the sprung
bodies are eliminated along the bridge with its rows: the wheels are eliminated first (each into
its element's rows and its sprung bodies), then the beam rows in order, each vehicle's sprung
DOFs joining the factorisation's front where their wheels' rows begin and leaving it where they
end. A car is a chain of *groups*, each of at most :data:`GROUP_SIZE` DOFs — the rear bogie
(bounce, pitch; under its wheels' rows), the body (between the bogies, where no wheel is), the
front bogie — each coupled to the next only: when one group leaves the front the next joins it
(a hand-over), so the front holds the band's rows and one group, a few more registers than the
band alone.

:func:`vehicle_chains` finds the groups and checks that the train has that shape; where it has
not (a wheel coupled to two groups, wheels coupled to each other, groups that overlap along the
bridge, a group larger than :data:`GROUP_SIZE`, trains with several motions), it returns None with
the reason, and the run keeps the iterated preconditioner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the most DOFs of one group (a rigid body's bounce and pitch); smaller groups are padded
GROUP_SIZE = 2


@dataclass(frozen=True)
class Chains:
    """The groups of every vehicle's sprung DOFs, in the order the factorisation meets them
    (along +x: vehicles rear to front, each one's chain in order).

    Per group: ``dofs`` (G, 2) global DOFs (−1 pads a one-DOF group), ``axles`` (G, 2) the
    range [first, last) of the axles whose wheels couple to it (−1, −1 for a group no wheel
    touches), ``following`` (G,) whether the next group is the next of its chain (a hand-over)
    rather than the start of the next vehicle's; ``pivot`` (G, 3) the group's block of K̂
    (00, 10, 11; a pad's 11 is 1), ``coupling`` (G, 4) K̂ between the next group's DOFs and this
    one's (i0 j0, i0 j1, i1 j0, i1 j1; zero where no hand-over). Per axle: ``axle_group`` (A,)
    the group its wheel couples to (−1: none) and ``axle_coupling`` (A, 2) K̂ between the wheel
    and that group's DOFs.
    """

    dofs: np.ndarray
    axles: np.ndarray
    following: np.ndarray
    pivot: np.ndarray
    coupling: np.ndarray
    axle_group: np.ndarray
    axle_coupling: np.ndarray

    @property
    def n_groups(self) -> int:
        return len(self.dofs)

    def wheeled_neighbours(self) -> tuple[np.ndarray, np.ndarray]:
        """Per group, the nearest group with wheels after it and before it in its chain (−1:
        none): where a body joins and leaves the front."""
        after = np.full(self.n_groups, -1, dtype=np.int64)
        before = np.full(self.n_groups, -1, dtype=np.int64)
        wheeled = self.axles[:, 0] >= 0
        for g in range(self.n_groups):
            k = g
            while self.following[k] and k + 1 < self.n_groups:
                k += 1
                if wheeled[k]:
                    after[g] = k
                    break
            k = g
            while k > 0 and self.following[k - 1]:
                k -= 1
                if wheeled[k]:
                    before[g] = k
                    break
        return after, before

    def int_table(self) -> np.ndarray:
        """The kernels' ``gint`` (tikwrc.kernels.layout)."""
        after, before = self.wheeled_neighbours()
        return np.column_stack([self.dofs, self.axles, self.following.astype(np.int64), after, before])

    def value_table(self) -> np.ndarray:
        """The kernels' ``gval``."""
        return np.column_stack([self.pivot, self.coupling])


def _groups_of(khat: np.ndarray, wheels: np.ndarray, sprung: np.ndarray) -> list[np.ndarray] | str:
    """The sprung DOFs (vehicle-local) of ``khat`` grouped: those that share a wheel (a bogie's
    bounce and pitch), then those no wheel touches by the wheel groups they couple (a body's)."""
    touching = {int(s): {int(w) for w in wheels if khat[w, s] != 0.0} for s in sprung}
    wheel_groups: list[list[int]] = []
    for s in (int(s) for s in sprung if touching[int(s)]):
        joined = [g for g in wheel_groups if any(touching[s] & touching[d] for d in g)]
        merged = [s] + [d for g in joined for d in g]
        wheel_groups = [g for g in wheel_groups if g not in joined] + [sorted(merged)]
    links: dict[frozenset, list[int]] = {}
    for s in (int(s) for s in sprung if not touching[int(s)]):
        key = frozenset(k for k, g in enumerate(wheel_groups) if np.any(khat[s, g] != 0.0))
        links.setdefault(key, []).append(s)
    groups = [np.array(g) for g in wheel_groups] + [np.array(g) for g in links.values()]
    if any(len(g) > GROUP_SIZE for g in groups):
        return f"a group of more than {GROUP_SIZE} coupled sprung DOFs"
    return groups


def _order(khat: np.ndarray, groups: list[np.ndarray], wheel_x: dict[int, float],
           touching: list[frozenset]) -> list[int] | str:
    """The groups' order along the bridge: the wheel groups by their wheels' positions, each
    link group between the wheel groups it couples; checks that each couples its neighbours
    only."""
    wheel_groups = sorted((k for k in range(len(groups)) if touching[k]),
                          key=lambda k: min(wheel_x[w] for w in touching[k]))
    if not wheel_groups:
        return "a vehicle whose sprung DOFs no wheel touches"

    def coupled(a: int, c: int) -> bool:
        return bool(np.any(khat[np.ix_(groups[a], groups[c])] != 0.0)) or bool(touching[a] & touching[c])

    order = list(wheel_groups)
    for k in range(len(groups)):
        if touching[k]:
            continue
        partners = [order.index(g) for g in wheel_groups if coupled(k, g)]
        if len(partners) == 2 and partners[1] == partners[0] + 1:
            order.insert(partners[1], k)
        elif len(partners) == 1:
            order.insert(partners[0] + 1, k)
        else:
            return "a body coupled to bogies that are not neighbours"
    for i in range(len(order)):
        for j in range(i + 2, len(order)):
            if coupled(order[i], order[j]):
                return "sprung groups coupled beyond their neighbours"
    return order


def vehicle_chains(system, a0: float, a1: float) -> Chains | str:
    """The :class:`Chains` of ``system``'s vehicles for ``K̂ = K + a0 M + a1 C``, or why the
    train does not have that shape (a string)."""
    if len(system.motions) > 1:
        return "vehicles with motions of their own"
    axle_of_dof = {int(d): i for i, d in enumerate(system.axle_dof) if d >= 0}
    element = float(np.max(system.bridge.elem_length)) if system.bridge.n_elements else 0.0
    chains = []  # per vehicle: (leftmost x, [(dofs, axles, pivot, x range)], couplings)
    for v, start in zip(system.vehicles, system.vehicle_start[:-1]):
        local_wheels = np.array([d for d in range(v.n_dof) if start + d in axle_of_dof], dtype=np.int64)
        sprung = np.array([d for d in range(v.n_dof) if start + d not in axle_of_dof], dtype=np.int64)
        if len(sprung) == 0:
            continue
        khat = v.stiffness + a0 * v.mass + a1 * v.damping
        wheel_block = khat[np.ix_(local_wheels, local_wheels)]
        if np.any(wheel_block - np.diag(np.diag(wheel_block)) != 0.0):
            return "wheels coupled to each other"
        groups = _groups_of(khat, local_wheels, sprung)
        if isinstance(groups, str):
            return groups
        axle = {int(d): axle_of_dof[int(start + d)] for d in local_wheels}
        wheel_x = {int(d): float(system.axle_x0[axle[int(d)]]) for d in local_wheels}
        touching = [frozenset(int(w) for w in local_wheels if np.any(khat[w, g] != 0.0)) for g in groups]
        for w in local_wheels:
            if sum(int(w) in t for t in touching) > 1:
                return "a wheel coupled to two sprung groups"
        order = _order(khat, groups, wheel_x, touching)
        if isinstance(order, str):
            return order
        entries = []
        for k in order:
            group_axles = sorted(axle[w] for w in touching[k])
            if group_axles and group_axles != list(range(group_axles[0], group_axles[-1] + 1)):
                return "a group's axles not consecutive"
            xs = [wheel_x[w] for w in touching[k]]
            entries.append((groups[k], (group_axles[0], group_axles[-1] + 1) if group_axles else (-1, -1),
                            (min(xs), max(xs)) if xs else None))
        spans = [e[2] for e in entries if e[2] is not None]
        for (_, hi), (lo, _) in zip(spans, spans[1:]):
            if lo - hi <= 2.0 * element:  # their rows must not meet: two elements apart
                return "a vehicle's wheel groups closer than two elements"
        chains.append((spans[0][0], spans[-1][1], entries, khat, start))
    if not chains:
        return "no sprung bodies"
    chains.sort(key=lambda c: c[0])
    for (_, hi, *_), (lo, *_) in zip(chains, chains[1:]):
        if lo - hi <= 2.0 * element:
            return "vehicles closer than two elements"

    dofs: list[np.ndarray] = []
    axles: list[tuple[int, int]] = []
    following: list[bool] = []
    pivot: list[list[float]] = []
    coupling: list[np.ndarray] = []
    axle_group = np.full(system.n_axles, -1, dtype=np.int64)
    axle_coupling = np.zeros((system.n_axles, GROUP_SIZE))
    for _, _, entries, khat, start in chains:
        for k, (local, span, _) in enumerate(entries):
            g = len(dofs)
            padded = np.full(GROUP_SIZE, -1, dtype=np.int64)
            padded[:len(local)] = start + local
            dofs.append(padded)
            axles.append(span)
            block = np.eye(GROUP_SIZE)
            block[:len(local), :len(local)] = khat[np.ix_(local, local)]
            pivot.append([block[0, 0], block[1, 0], block[1, 1]])
            between = np.zeros((GROUP_SIZE, GROUP_SIZE))
            if k + 1 < len(entries):
                after = entries[k + 1][0]
                between[:len(after), :len(local)] = khat[np.ix_(after, local)]
            coupling.append(between.ravel())
            following.append(k + 1 < len(entries))
            for w in range(*span) if span[0] >= 0 else ():
                local_wheel = int(system.axle_dof[w]) - start
                axle_group[w] = g
                axle_coupling[w, :len(local)] = khat[local_wheel, local]
    return Chains(dofs=np.array(dofs, dtype=np.int64), axles=np.array(axles, dtype=np.int64),
                  following=np.array(following, dtype=bool), pivot=np.array(pivot),
                  coupling=np.array(coupling), axle_group=axle_group, axle_coupling=axle_coupling)


__all__ = ["GROUP_SIZE", "Chains", "vehicle_chains"]
