"""Replay memories: the last ``capacity`` transitions, first in first out, per (seed, memory).

Each (seed, memory) pair owns a TorchRL ``ReplayBuffer`` over a ``LazyTensorStorage``
with a ``RoundRobinWriter``. Seeds get separate buffers (rather than riding along in one) because
a seed writes only when its UAV acted: after coverage completes mid-cycle the later UAVs store
nothing, and one shared write pointer would put gaps into that seed's memory.

A transition is stored as one flat float row laid out by a :class:`RowLayout`: a plain-tensor
storage writes in microseconds, a nested TensorDict in a millisecond, and the memory is written
after every single UAV action.

Memories are indexed by UAV in local mode and in the authors' global mode (one memory per UAV
feeding the shared network); the paper's text gives the global network one collective memory
(``collective=True``, switch ``global_memory``), which receives every UAV's transitions in order.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBuffer, RoundRobinWriter

from uavswarm.errors import UavswarmError
from uavswarm.seeding import MEMORY_SAMPLING, derive_seed


class RowLayout:
    """The named fields of a flat float row, in order, each with its shape.

    ``RowLayout(observation=(C, H, W), action=(), reward=(1,))`` lays a row out as
    ``[observation (C*H*W columns) | action (1) | reward (1)]``. A field of shape ``()`` takes
    one column and decodes without a trailing dimension.

    Attributes:
        shapes: field name -> shape, in row order.
        slices: field name -> its columns.
        width: columns per row.
    """

    def __init__(self, **fields: Sequence[int]):
        self.shapes = {name: torch.Size(shape) for name, shape in fields.items()}
        self.slices: dict[str, slice] = {}
        start = 0
        for name, shape in self.shapes.items():
            self.slices[name] = slice(start, start + shape.numel())
            start += shape.numel()
        self.width = start

    def encode(self, **tensors: torch.Tensor) -> torch.Tensor:
        """The rows ``[..., width]`` (float32) of every field, each given as ``[..., *shape]``."""
        if tensors.keys() != self.shapes.keys():
            raise ValueError(f"fields {sorted(tensors)} do not match the layout's {sorted(self.shapes)}")
        parts = []
        for name, shape in self.shapes.items():
            tensor = tensors[name]
            batch = tensor.shape[: tensor.dim() - len(shape)]
            if tensor.shape[len(batch) :] != shape:
                raise ValueError(f"{name}: shape {tuple(tensor.shape)} does not end in {tuple(shape)}")
            parts.append(tensor.reshape(*batch, shape.numel()).float())
        return torch.cat(parts, dim=-1)

    def field(self, rows: torch.Tensor, name: str) -> torch.Tensor:
        """Field ``name`` of ``rows`` ``[..., width]`` as a float view ``[..., *shape]``."""
        span, shape = self.slices[name], self.shapes[name]
        if not shape:
            return rows[..., span.start]
        return rows[..., span].unflatten(-1, shape)

    def decode(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        """Every field of ``rows`` ``[..., width]`` as a float view; writing to one writes the rows."""
        return {name: self.field(rows, name) for name in self.shapes}


def make_fifo(
    capacity: int, device: str | torch.device = "cpu", generator: torch.Generator | None = None
) -> ReplayBuffer:
    """A FIFO memory of ``capacity`` transitions (``generator`` drives its sampling)."""
    return ReplayBuffer(
        storage=LazyTensorStorage(capacity, device=device), writer=RoundRobinWriter(), generator=generator
    )


def make_fifos(
    seeds: list[int], n_memories: int, capacity: int, device: str | torch.device = "cpu"
) -> tuple[list[list[ReplayBuffer]], list[list[torch.Generator]]]:
    """``n_memories`` FIFOs per seed, ``[seed][memory]``, and the generators that sample them.

    Memory ``m`` of seed ``s`` samples from the stream ``(s, MEMORY_SAMPLING, m)``. The generators
    are returned so that a checkpoint can save and restore them in place (``ReplayBuffer.load_state_dict``
    would swap in a new generator object).
    """
    generators = [
        [torch.Generator().manual_seed(derive_seed(s, MEMORY_SAMPLING, m)) for m in range(n_memories)] for s in seeds
    ]
    buffers = [[make_fifo(capacity, device, g) for g in per_seed] for per_seed in generators]
    return buffers, generators


def mismatch(what: str, got, expected) -> UavswarmError:
    """The error for a checkpoint whose ``what`` is ``got`` where this run has ``expected``."""
    return UavswarmError(f"checkpoint does not match this run: {what} {got}, expected {expected}")


def check_keys(what: str, state, keys: list[str]) -> None:
    """Raise :func:`mismatch` unless ``state`` is a dict with exactly ``keys``."""
    got = sorted(state) if isinstance(state, dict) else type(state).__name__
    if got != sorted(keys):
        raise mismatch(f"{what} with keys", got, sorted(keys))


def check_tensor(what: str, value, shape: Sequence[int], dtype: torch.dtype) -> None:
    """Raise :func:`mismatch` unless ``value`` is a ``dtype`` tensor of ``shape``."""
    if not isinstance(value, torch.Tensor):
        raise mismatch(what, type(value).__name__, "a tensor")
    if value.shape != torch.Size(shape):
        raise mismatch(f"{what} of shape", tuple(value.shape), tuple(shape))
    if value.dtype != dtype:
        raise mismatch(f"{what} of dtype", value.dtype, dtype)


def check_rows(what: str, rows, width: int, capacity: int | None = None) -> None:
    """Raise :func:`mismatch` unless ``rows`` is float32 ``[count, width]`` (``count <= capacity``)."""
    if not isinstance(rows, torch.Tensor) or rows.dim() != 2:
        raise mismatch(what, getattr(rows, "shape", type(rows).__name__), f"rows [count, {width}]")
    if rows.shape[1] != width:
        raise mismatch(f"{what} width", rows.shape[1], width)
    if capacity is not None and rows.shape[0] > capacity:
        raise mismatch(f"{what} length", rows.shape[0], f"at most {capacity}")
    check_tensor(what, rows, rows.shape, torch.float32)


def check_grid(what: str, grid, n_seeds: int, n_memories: int) -> None:
    """Raise :func:`mismatch` unless ``grid`` is ``n_seeds`` lists of ``n_memories`` entries."""
    shape = [len(row) if isinstance(row, list) else None for row in grid] if isinstance(grid, list) else None
    if shape != [n_memories] * n_seeds:
        raise mismatch(f"{what} per seed", shape, [n_memories] * n_seeds)


def check_generator_state(what: str, state) -> None:
    """Raise :func:`mismatch` unless ``state`` is a CPU generator's state."""
    check_tensor(what, state, torch.Generator().get_state().shape, torch.uint8)


def fifos_state(buffers: list[list[ReplayBuffer]], generators: list[list[torch.Generator]], width: int) -> list:
    """What the FIFOs ``[seed][memory]`` (rows ``width`` wide) do next depends on, per FIFO: its
    ``rows`` in storage order, the writer's ``cursor`` and ``write_count``, the sampling ``generator``."""
    states = []
    for per_seed, per_seed_generators in zip(buffers, generators):
        states.append([])
        for buffer, generator in zip(per_seed, per_seed_generators):
            writer = buffer.writer.state_dict()
            states[-1].append(
                {
                    "rows": buffer[:].clone() if len(buffer) else torch.zeros(0, width),
                    "cursor": writer["_cursor"],
                    "write_count": writer["_write_count"],
                    "generator": generator.get_state(),
                }
            )
    return states


def check_fifos_state(states, n_seeds: int, n_memories: int, capacity: int, width: int) -> None:
    """Raise :class:`UavswarmError` unless ``states`` fits :func:`make_fifos`' FIFOs of rows ``width`` wide."""
    check_grid("memories", states, n_seeds, n_memories)
    for per_seed in states:
        for state in per_seed:
            check_keys("memory state", state, ["rows", "cursor", "write_count", "generator"])
            check_rows("memory", state["rows"], width, capacity)
            cursor, count = state["cursor"], state["write_count"]
            if not isinstance(cursor, int) or not 0 <= cursor < capacity:
                raise mismatch("memory write cursor", cursor, f"0 to {capacity - 1}")
            if not isinstance(count, int) or count < len(state["rows"]):
                raise mismatch("memory write count", count, f"at least {len(state['rows'])}")
            check_generator_state("memory sampling generator", state["generator"])


def load_fifos_state(buffers: list[list[ReplayBuffer]], generators: list[list[torch.Generator]], states: list) -> None:
    """Restore :func:`fifos_state`'s output (checked by :func:`check_fifos_state`)."""
    for per_seed, per_seed_generators, per_seed_states in zip(buffers, generators, states):
        for buffer, generator, state in zip(per_seed, per_seed_generators, per_seed_states):
            buffer.empty()
            if len(state["rows"]):
                buffer.extend(state["rows"].to(buffer.storage.device))  # back into slots 0..count-1
            # extend left the cursor at ``count``; in a full memory the oldest row may sit anywhere
            buffer.writer.load_state_dict({"_cursor": state["cursor"], "_write_count": state["write_count"]})
            generator.set_state(state["generator"])  # the very generator the buffer samples with


class SwarmMemories:
    """FIFO memories for ``n_seeds`` runs of ``n_uavs`` UAVs.

    A transition is one flat float row of :attr:`layout`:
    ``[observation | next_observation | action | reward | terminated]``.

    Args:
        seeds: the run seeds (each memory samples from its own stream).
        n_uavs: UAVs per run.
        capacity: transitions kept per memory.
        obs_shape: shape of one observation (``(C, H, W)``).
        collective: one memory per seed for all UAVs instead of one per UAV.
    """

    def __init__(
        self,
        seeds: list[int],
        n_uavs: int,
        capacity: int,
        obs_shape,
        collective: bool = False,
        device="cpu",
    ):
        self.n_seeds, self.n_uavs, self.capacity = len(seeds), n_uavs, capacity
        self.obs_shape = torch.Size(obs_shape)
        self.collective = collective
        self.device = device
        self.layout = RowLayout(
            observation=self.obs_shape, next_observation=self.obs_shape, action=(), reward=(1,), terminated=(1,)
        )
        self.n_memories = 1 if collective else n_uavs
        self.buffers, self.generators = make_fifos(seeds, self.n_memories, capacity, device)

    @property
    def width(self) -> int:
        """Floats per stored transition."""
        return self.layout.width

    def memory_of(self, uav: int) -> int:
        """Index of the memory that receives (and trains on) ``uav``'s transitions."""
        return 0 if self.collective else uav

    def add(self, uav: int, transitions: TensorDictBase, rows: torch.Tensor) -> None:
        """Store ``transitions`` ``[S]`` of ``uav`` for the seeds in ``rows`` ``[S]`` bool.

        ``transitions`` holds ``observation``, ``action`` and ``("next", "observation" |
        "reward" | "terminated")``.
        """
        flat = self.layout.encode(
            observation=transitions["observation"],
            next_observation=transitions["next", "observation"],
            action=transitions["action"],
            reward=transitions["next", "reward"].reshape(-1, 1),
            terminated=transitions["next", "terminated"].reshape(-1, 1),
        )  # [S, width]
        m = self.memory_of(uav)
        for s in rows.nonzero().flatten().tolist():
            self.buffers[s][m].add(flat[s])

    def sizes(self, uav: int) -> list[int]:
        """Transitions held, per seed, by the memory that trains after ``uav``'s action."""
        m = self.memory_of(uav)
        return [len(self.buffers[s][m]) for s in range(self.n_seeds)]

    def batch(self, uav: int) -> tuple[TensorDict, torch.Tensor]:
        """The whole memory that trains after ``uav``'s action, for every seed.

        Returns ``(data [S, capacity], mask [S, capacity])``; a memory not yet full is padded
        and its padding masked out. The training loss is a mean over the whole memory, so the
        order of the entries does not matter.
        """
        m = self.memory_of(uav)
        rows = torch.zeros(self.n_seeds, self.capacity, self.width, device=self.device)
        mask = torch.zeros(self.n_seeds, self.capacity, dtype=torch.bool, device=self.device)
        for s in range(self.n_seeds):
            buf = self.buffers[s][m]
            count = len(buf)
            if count:
                rows[s, :count] = buf[:]
                mask[s, :count] = True
        return self._unflatten(rows), mask

    def _unflatten(self, rows: torch.Tensor) -> TensorDict:
        """Flat rows ``[S, K, width]`` as the transitions tensordict ``[S, K]``."""
        f = self.layout.decode(rows)
        terminal = f["terminated"].bool()
        return TensorDict(
            {
                "observation": f["observation"],
                "action": f["action"].long(),
                "next": {
                    "observation": f["next_observation"],
                    "reward": f["reward"],
                    "terminated": terminal,
                    "done": terminal.clone(),
                },
            },
            batch_size=rows.shape[:2],
        )

    def state_dict(self) -> dict:
        """A snapshot of everything the memories do next depends on; ``torch.load(weights_only=True)``
        reads it back. ``"fifos"``: per ``[seed][memory]``, see :func:`fifos_state`."""
        return {"fifos": fifos_state(self.buffers, self.generators, self.width)}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s output; raises :class:`UavswarmError` (and changes nothing)
        when it was saved by memories of other seeds, UAVs, capacity or observation shape."""
        check_keys("memory state", state, ["fifos"])
        check_fifos_state(state["fifos"], self.n_seeds, self.n_memories, self.capacity, self.width)
        load_fifos_state(self.buffers, self.generators, state["fifos"])
