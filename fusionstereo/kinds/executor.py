"""The executor contract: where a study's tasks run.

``submit_all(fn, tasks)`` yields ``(index, result)`` pairs as tasks finish, in any order;
``result`` is ``fn(tasks[index])`` or the exception that escaped it (a worker that died, a
lost connection), which the runner records against every run of that task.
``n_workers`` says how many tasks run at once: each task then runs with the machine's cores
divided among them (``fusionstereo.matching.threads``), never cores x cores threads.
``close()`` is called once the study's last tasks are done: an executor may keep its workers
between ``submit_all`` calls (a study's design runs, then its validation runs) and let them
go there.

Import from the package root: ``from fusionstereo import Executor``.
"""
from __future__ import annotations

from typing import Callable, ClassVar, Iterator

from ..plugin.base import Plugin


class Executor(Plugin):
    kind: ClassVar[str] = "executor"

    @property
    def n_workers(self) -> int:
        return 1

    def submit_all(self, fn: Callable, tasks: list) -> Iterator[tuple[int, object]]:
        raise NotImplementedError

    def close(self) -> None:
        """Let go of the workers kept between ``submit_all`` calls (none by default)."""
