"""The /plan requests of a run: when the next one may go out, its number, whether its answer came in time, and
the plan the answer named (the only control sequence the run executes). After a refused request the next one
waits for a target measurement newer than the refused one went out: asking again from the very state the planner
just refused would only be refused again. Pure; times are sim seconds."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class PlanRequests:
    """Request bookkeeping of :class:`~ca3p_controller.supervisor.RunSupervisor` (its run state is its own)."""

    #: number of the latest request; it counts on across runs, so an answer to an earlier run's request never matches
    request_id: int = 0
    pending: bool = False  #: a request is to go out, at ``not_before`` or later
    not_before: float = float("-inf")  #: sim s: no request before this (the retry delay after a failed one)
    sent_at: float | None = None  #: sim s the outstanding request went out (None: none outstanding)
    answered_at: float = 0.0  #: sim s the latest accepted answer came
    expected_plan_id: int | None = None  #: the plan id the latest accepted answer named
    failures: int = 0  #: failed /plan answers (empty paths, timeouts) in this run
    last_sent_at: float | None = None  #: sim s the latest request went out (answered or not)
    #: sim s: after a refused request, the next one waits for a target measurement newer than this (the refused
    #: request's send time); None: no such wait
    fresh_after: float | None = None

    def new_run(self) -> None:
        """Forget the previous run's plan, failures, retry delay and outstanding request (the numbering goes on)."""
        self.expected_plan_id, self.failures = None, 0
        self.not_before, self.sent_at, self.fresh_after = float("-inf"), None, None

    def due(self, t: float, target_stamp: float | None = None, fresh_wait: float = float("inf")) -> bool:
        """True when a request is to go out at sim time ``t``: one is pending, the retry delay has passed and, after
        a refused request, the newest target measurement (``target_stamp``, sim s; None: none yet) is newer than
        the refused request, or ``fresh_wait`` s have passed since the retry delay without one (then the planner
        judges the scene's staleness itself)."""
        if not (self.pending and t >= self.not_before):
            return False
        if self.fresh_after is None or (target_stamp is not None and target_stamp > self.fresh_after):
            return True
        return t >= self.not_before + fresh_wait

    def send(self, t: float) -> int:
        """A request goes out at sim time ``t``: its number."""
        self.request_id += 1
        self.pending, self.sent_at, self.last_sent_at, self.fresh_after = False, float(t), float(t), None
        return self.request_id

    def take_answer(self, request_id: int | None) -> bool:
        """An answer came: True (and no request is outstanding any more) when it answers the outstanding request
        (``request_id`` None: whichever it is); False for an answer to an earlier request, or to none."""
        if self.sent_at is None or (request_id is not None and int(request_id) != self.request_id):
            return False
        self.sent_at = None
        return True

    def accept(self, plan_id: int, t: float) -> None:
        """The answer named ``plan_id`` at sim time ``t``: only its control sequence is to be executed."""
        self.expected_plan_id, self.answered_at = int(plan_id), float(t)

    def is_expected(self, plan_id: int) -> bool:
        """True when ``plan_id`` is the plan the latest accepted answer named."""
        return int(plan_id) == self.expected_plan_id

    def timed_out(self, t: float, limit: float) -> bool:
        """True (and the request no longer outstanding) when the outstanding request has waited over ``limit`` s."""
        if self.sent_at is None or t - self.sent_at <= limit:
            return False
        self.sent_at = None
        return True

    def failed(self) -> int:
        """Count a failed answer; returns the failures of this run so far."""
        self.failures += 1
        return self.failures

    def retry(self, t: float, delay: float) -> None:
        """The latest request was refused: ask again, not before ``delay`` s after sim time ``t``, and not before a
        target measurement newer than the refused request has come (:meth:`due`)."""
        self.pending, self.not_before = True, float(t) + delay
        self.fresh_after = self.last_sent_at

    def cancel(self) -> None:
        """No request is to go out and none is awaited."""
        self.pending, self.sent_at = False, None
