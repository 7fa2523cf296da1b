"""The MPI master and its workers talking point to point on a group's communicator.

Why not ``mpi4py.futures``: its executor runs a thread beside the master's that receives each
reply with a blocking ``recv`` (a pickle of ~0.7 MB for a 4096-cell chunk). MPICH's blocking
receive spins, yielding the core, while the sending worker waits for a core of its own: measured
with ``perf`` on 3 oversubscribed ranks, that thread took a core for the whole run, most of it in
``sched_yield`` inside ``MPI_Mrecv``, and it gives each worker one task at a time (the second
chunk "in flight" waited in the master's queue, not on the worker). BENCHMARKS.md, "The master's
ceiling", has the profiles and the comparison.

Here the master's one thread does it all, with no blocking MPI call on its path:

- a **task** is a small int64 array: the task's number, then the (first, end) pairs of its runs of
  consecutive cells (``cell_runs``), sent with ``Isend``; two tasks are on each worker at
  a time, so that a worker finds its next chunk waiting when it ends one;
- a **reply** is one packed byte buffer (``ReplyLayout``): a header (the task's number, its cells,
  what follows), the cell numbers, every column, the strobe points. The master posts its receive
  (``Irecv``, the uppercase buffer API: no pickle) for each worker's next reply in a buffer made
  once per worker, grown to the largest chunk it was given, and copies the columns out when it
  completes. A chunk's distinct failure messages (free text, rare) follow as a small pickled
  message; so does a whole result that does not fit the layout (an ``evaluate=`` hook of its own);
- the master drives completions with ``MPI.Request.Testsome`` over one receive a worker and sleeps
  a short, growing time (POLL_MIN_SECONDS to POLL_MAX_SECONDS) only when nothing has completed;
- a worker takes tasks until a stop message; it polls for the next task the same way when it has
  none, and sends each reply with ``Isend`` from one of two buffers, so that it computes the next
  chunk while the master takes the last one.

The replies of one worker arrive in the order of its tasks (MPI does not reorder messages between
two ranks on one communicator), which is how the master knows which chunk a reply is; the task's
number in the header is checked against it.
"""
from __future__ import annotations

import collections
import math
import pickle
import time
from typing import Any, Callable, Iterator

import numpy as np

from rocksweep.atlas.writer import CellResults
from rocksweep.sweep.interrupt import STOP

TAG_TASK, TAG_REPLY, TAG_EXTRA, TAG_STOP = 21, 22, 23, 24
POLL_MIN_SECONDS = 20e-6   # the first sleep when nothing has completed; it doubles up to
POLL_MAX_SECONDS = 1e-3    # this, and starts again at each completion (a wait costs no CPU)
HEADER_WORDS = 4           # int64: task number, cells, what follows (EXTRA_*), unused
EXTRA_NONE, EXTRA_FAILURES, EXTRA_WHOLE = 0, 1, 2


class ReplyLayout:
    """Where each part of a chunk's reply lies in its packed buffer, for chunks of ``n`` cells:
    the header, the cell numbers (int64), the columns of ``template`` (an ``empty_results``) by
    decreasing item size, so that every column starts aligned, then the two strobe arrays."""

    def __init__(self, template: CellResults, strobe_points: int) -> None:
        columns = sorted(template.columns.items(), key=lambda item: -item[1].dtype.itemsize)
        self.columns = [(name, column.dtype) for name, column in columns]
        self.strobe_points = strobe_points
        self.cell_bytes = 8 + sum(dtype.itemsize for _, dtype in self.columns) + 16 * strobe_points

    def nbytes(self, n: int) -> int:
        return 8 * HEADER_WORDS + n * self.cell_bytes

    def fits(self, result: CellResults) -> bool:
        """Whether ``result`` has exactly this layout's columns and strobe points (else it is sent pickled)."""
        n = len(result)
        if result.lead is not None or len(result.columns) != len(self.columns):
            return False
        for name, dtype in self.columns:
            column = result.columns.get(name)
            if column is None or column.dtype != dtype or column.shape != (n,):
                return False
        k = self.strobe_points
        strobes = (result.strobe_theta, result.strobe_dtheta)
        if k:
            return all(s is not None and s.shape == (n, k) and s.dtype == np.float64 for s in strobes)
        return all(s is None for s in strobes)

    def pack(self, result: CellResults, task: int, buffer: np.ndarray, extra: int) -> np.ndarray:
        """``result`` written into ``buffer`` (uint8, at least ``nbytes(len(result))``): the bytes to send."""
        n = len(result)
        header = buffer[:8 * HEADER_WORDS].view(np.int64)
        header[:] = (task, n, extra, 0)
        offset = 8 * HEADER_WORDS
        for values in self._parts(result):
            size = values.size * values.dtype.itemsize
            buffer[offset:offset + size].view(values.dtype)[:] = values.ravel()
            offset += size
        return buffer[:offset]

    def unpack(self, buffer: np.ndarray, n: int) -> CellResults:
        """A ``CellResults`` of ``n`` cells from ``buffer``, which is then free to reuse: one copy
        of the packed bytes, every array a view into it."""
        data = buffer[:self.nbytes(n)].copy()
        offset = 8 * HEADER_WORDS

        def take(dtype: np.dtype, count: int) -> np.ndarray:
            nonlocal offset
            size = count * dtype.itemsize
            values = data[offset:offset + size].view(dtype)
            offset += size
            return values

        cols = take(np.dtype(np.int64), n)
        columns = {name: take(dtype, n) for name, dtype in self.columns}
        k = self.strobe_points
        theta = take(np.dtype(np.float64), n * k).reshape(n, k) if k else None
        dtheta = take(np.dtype(np.float64), n * k).reshape(n, k) if k else None
        return CellResults(lead=None, cols=cols, columns=columns, strobe_theta=theta, strobe_dtheta=dtheta)

    def _parts(self, result: CellResults) -> Iterator[np.ndarray]:
        yield np.asarray(result.cols, dtype=np.int64)
        for name, _ in self.columns:
            yield result.columns[name]
        if self.strobe_points:
            yield result.strobe_theta
            yield result.strobe_dtheta


def header(buffer: np.ndarray) -> tuple[int, int, int]:
    """(task number, cells, what follows) of a packed reply."""
    words = buffer[:8 * HEADER_WORDS].view(np.int64)
    return int(words[0]), int(words[1]), int(words[2])


def cell_runs(cells: np.ndarray) -> np.ndarray:
    """Increasing cell numbers as (first, end) pairs of their runs of consecutive numbers: what a
    task carries, a few numbers for a chunk of any size."""
    cells = np.asarray(cells, dtype=np.int64)
    if not cells.size:
        return np.zeros((0, 2), dtype=np.int64)
    if cells[-1] - cells[0] == cells.size - 1:   # one run (the common case): no pass over the cells
        return np.array([[cells[0], cells[-1] + 1]], dtype=np.int64)
    breaks = np.flatnonzero(np.diff(cells) != 1) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [cells.size]])
    return np.stack([cells[starts], cells[ends - 1] + 1], axis=1)


def cells_of_runs(runs: np.ndarray) -> np.ndarray:
    """The cell numbers of ``cell_runs``' pairs."""
    if not len(runs):
        return np.zeros(0, dtype=np.int64)
    return np.concatenate([np.arange(a, b, dtype=np.int64) for a, b in runs])


class Master:
    """The master's side: ``map`` hands out chunks and yields the results as they come back.
    ``abandoned`` counts the chunks still on workers when an interrupted run stopped waiting for
    them (after ``grace`` seconds); ``task_bytes`` is the size of the first task sent."""

    def __init__(self, comm: Any, layout: ReplyLayout, workers: int, in_flight: int, grace: float) -> None:
        from mpi4py import MPI

        self.MPI, self.comm, self.layout = MPI, comm, layout
        self.workers, self.in_flight, self.grace = workers, in_flight, grace
        self.abandoned = 0
        self.task_bytes = 0
        self._tasks = 0
        self._buffers: list[np.ndarray | None] = [None] * workers
        # the state of ``map``, kept so that ``drain`` can take the replies still due
        self._queues: list[collections.deque] = [collections.deque() for _ in range(workers)]
        self._receives: list[Any] = []
        self._completed: list[int] = []   # workers whose reply is in but not yet taken

    def map(self, cells: Any, sizer: Any) -> Iterator[CellResults]:
        """The results of the chunks of ``cells`` (an ``engine._Cells``) in the sizes ``sizer`` asks."""
        MPI, comm = self.MPI, self.comm
        queues = self._queues
        receives = self._receives = [MPI.REQUEST_NULL] * self.workers
        sends: list[tuple[Any, np.ndarray]] = []   # tasks sent: kept until MPI is done with them
        post = self._post

        def submit(w: int) -> None:
            if STOP.requested:
                return
            chunk = cells.take(sizer.next_size(cells.left))
            if chunk is None:
                return
            self._tasks += 1
            task = np.concatenate([[self._tasks], cell_runs(chunk).ravel()]).astype(np.int64)
            self.task_bytes = self.task_bytes or task.nbytes
            sends.append((comm.Isend([task, MPI.INT64_T], dest=w + 1, tag=TAG_TASK), task))
            queues[w].append((self._tasks, chunk))
            if len(queues[w]) == 1:
                post(w)
            if len(sends) > 4 * self.workers:   # forget the tasks MPI has finished sending
                MPI.Request.Testsome([r for r, _ in sends])
                sends[:] = [(r, t) for r, t in sends if r != MPI.REQUEST_NULL]

        for _ in range(self.in_flight):
            for w in range(self.workers):
                submit(w)
        grace_end = math.inf
        pause = POLL_MIN_SECONDS
        try:
            while any(queues):
                done = MPI.Request.Testsome(receives)
                if STOP.requested and grace_end == math.inf:
                    grace_end = time.monotonic() + self.grace
                if not done:
                    if time.monotonic() > grace_end:
                        self.abandoned = sum(len(q) for q in queues)
                        return
                    time.sleep(pause)
                    pause = min(POLL_MAX_SECONDS, 2 * pause)
                    continue
                pause = POLL_MIN_SECONDS
                self._completed[:] = done
                while self._completed:
                    w = self._completed.pop(0)
                    number, chunk = queues[w].popleft()
                    result = self._result(w, number, chunk)
                    if queues[w]:
                        post(w)
                    submit(w)   # before the result is written: the worker's next task is on its way
                    yield result
        finally:
            for request, _ in sends:
                if request != MPI.REQUEST_NULL and not self.abandoned:
                    request.Wait()

    def _post(self, w: int) -> None:
        """The receive of worker ``w``'s next reply, sized for the chunk at the head of its queue."""
        need = self.layout.nbytes(len(self._queues[w][0][1]))
        buffer = self._buffers[w]
        if buffer is None or buffer.nbytes < need:
            buffer = self._buffers[w] = np.empty(need, dtype=np.uint8)
        self._receives[w] = self.comm.Irecv([buffer, self.MPI.BYTE], source=w + 1, tag=TAG_REPLY)

    def drain(self, seconds: float) -> bool:
        """Take and drop every reply still due, for a master that cannot go on (its atlas failed):
        a worker's send of a large reply ends only when the master receives it, so a master that
        stopped receiving would leave its workers waiting for ever. True when every reply came
        within ``seconds``; else ``abandoned`` counts the chunks still out."""
        MPI, queues = self.MPI, self._queues
        deadline = time.monotonic() + seconds
        while any(queues):
            done = self._completed + list(MPI.Request.Testsome(self._receives) or [])
            self._completed = []
            if not done:
                if time.monotonic() > deadline:
                    self.abandoned = sum(len(q) for q in queues)
                    return False
                time.sleep(POLL_MAX_SECONDS)
                continue
            for w in done:
                queues[w].popleft()
                if header(self._buffers[w])[2] != EXTRA_NONE:
                    self.comm.recv(source=w + 1, tag=TAG_EXTRA)
                if queues[w]:
                    self._post(w)
        return True

    def _result(self, w: int, number: int, chunk: np.ndarray) -> CellResults:
        buffer = self._buffers[w]
        task, n, extra = header(buffer)
        if task != number or n != len(chunk):
            raise RuntimeError(f"worker rank {w + 1} answered task {task} of {n} cells where task {number} "
                               f"of {len(chunk)} cells was due: the master and its workers disagree")
        if extra == EXTRA_WHOLE:
            return self.comm.recv(source=w + 1, tag=TAG_EXTRA)
        result = self.layout.unpack(buffer, n)
        if extra == EXTRA_FAILURES:
            result.failures = tuple(self.comm.recv(source=w + 1, tag=TAG_EXTRA))
        return result

    def stop(self) -> None:
        """Tell every worker that there are no more tasks (each ends its ``serve``)."""
        requests = [self.comm.Isend([np.zeros(0, dtype=np.int64), self.MPI.INT64_T], dest=w + 1, tag=TAG_STOP)
                    for w in range(self.workers)]
        self.MPI.Request.Waitall(requests)


def serve(comm: Any, compute: Callable[[np.ndarray], CellResults], layout: ReplyLayout) -> None:
    """A worker's loop: the tasks from rank 0 of ``comm``, each chunk's cells given to ``compute``
    (``engine.shared_chunk``: the chunk's results, whatever happened) and the results sent back
    packed by ``layout``, until the stop message."""
    from mpi4py import MPI

    status = MPI.Status()
    buffers: list[np.ndarray] = [np.zeros(0, dtype=np.uint8), np.zeros(0, dtype=np.uint8)]
    sending: list[list[Any]] = [[], []]   # the requests (and objects) of the reply sent from each buffer
    turn = 0
    pause = POLL_MIN_SECONDS
    while True:
        if not comm.Iprobe(source=0, tag=MPI.ANY_TAG, status=status):
            time.sleep(pause)
            pause = min(POLL_MAX_SECONDS, 2 * pause)
            continue
        pause = POLL_MIN_SECONDS
        task = np.empty(status.Get_count(MPI.INT64_T), dtype=np.int64)
        comm.Recv([task, MPI.INT64_T], source=0, tag=status.Get_tag())
        if status.Get_tag() == TAG_STOP:
            break
        number, chunk = int(task[0]), cells_of_runs(task[1:].reshape(-1, 2))
        result = compute(chunk)
        MPI.Request.Waitall([r for r in sending[turn] if isinstance(r, MPI.Request)])
        sending[turn] = _send_reply(comm, layout, result, number, buffers, turn)
        turn = 1 - turn
    MPI.Request.Waitall([r for pending in sending for r in pending if isinstance(r, MPI.Request)])


def _send_reply(comm: Any, layout: ReplyLayout, result: CellResults, number: int, buffers: list[np.ndarray],
                turn: int) -> list[Any]:
    """Send ``result`` packed from ``buffers[turn]`` (grown as needed), and its extra message if
    any; the requests and the objects they send, to be waited for before the buffer is reused."""
    from mpi4py import MPI

    n = len(result)
    whole = not layout.fits(result)
    extra = EXTRA_WHOLE if whole else (EXTRA_FAILURES if result.failures else EXTRA_NONE)
    need = layout.nbytes(0 if whole else n)
    if buffers[turn].nbytes < need:
        buffers[turn] = np.empty(need, dtype=np.uint8)
    if whole:
        packed = buffers[turn][:need]
        packed[:8 * HEADER_WORDS].view(np.int64)[:] = (number, n, extra, 0)
    else:
        packed = layout.pack(result, number, buffers[turn], extra)
    pending: list[Any] = [comm.Isend([packed, MPI.BYTE], dest=0, tag=TAG_REPLY)]
    if extra != EXTRA_NONE:
        body = pickle.dumps(result if whole else list(result.failures), protocol=pickle.HIGHEST_PROTOCOL)
        pending += [comm.Isend([body, MPI.BYTE], dest=0, tag=TAG_EXTRA), body]
    return pending
