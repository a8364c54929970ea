r"""The operator's internal forward model (a Smith predictor of its own commands) and its trust in it.

It remembers what it sent and integrates those commands (``robot.integrate``,
exact arcs) forward from the pose it sees over :math:`cL`, :math:`c` =
``latency_compensation``. With fixed delays and :math:`c = 1` that is the pose
at which a command sent now takes effect. It compares what it sees with what it
predicted for that view; when they disagree (the robot is blocked, or the agent
overrules it) it trusts the model less (``model_trust_tolerance_m``).
"""

from __future__ import annotations

import math
from collections import deque

from ...kinematics import RobotModel
from ...types import Pose2D, Twist
from .params import OperatorParams

__all__ = ["ForwardModel", "MODEL_STEP_S"]

#: Time step of the operator's internal forward model [s]: its sent commands are averaged over chunks of
#: this length and each chunk is integrated as one exact arc (a coarse mental model, and a cheap one:
#: about 13 arcs per tick at 2.5 s of latency instead of 50).
MODEL_STEP_S = 0.2


class ForwardModel:
    """Commands sent over the last ``latency_s``, the predictions made from them, and the trust in them.

    Args:
        params: Operator traits (``latency_compensation``, ``model_trust_tolerance_m``).
        robot: Robot model (``integrate``).
        latency_s: Perceived latency L [s] (> 0).
    """

    def __init__(self, params: OperatorParams, robot: RobotModel, latency_s: float) -> None:
        self.params = params
        self.robot = robot
        self.latency_s = latency_s
        self.reset()

    def reset(self) -> None:
        """Forget the sent commands, the predictions, and regain full trust."""
        # commands sent (time [s], Twist), newest last, kept for latency_s
        self._sent: deque[tuple[float, Twist]] = deque()
        # predictions (time [s] at which that view is due, predicted pose), and the trust in them
        self._predictions: deque[tuple[float, Pose2D]] = deque()
        self._trust = 1.0
        self._t_trust: float | None = None

    def sent(self, t: float, command: Twist) -> None:
        """Remember a command sent at ``t`` [s] (those older than the latency are dropped)."""
        sent = self._sent
        sent.append((float(t), command))
        while len(sent) > 1 and sent[1][0] <= t - self.latency_s:
            sent.popleft()

    def predict(self, t: float, seen_pose: Pose2D) -> tuple[Pose2D, float]:
        """The pose ``c * L`` ahead of the seen one, and the unseen rotation.

        The commands sent during ``[t - L, t]`` are the ones the robot executes
        from the seen instant until a command sent now takes effect (fixed
        delays); the model integrates those of ``[t - L, t - L + c L]`` from
        ``seen_pose`` (each held until the next one; zero before the first),
        averaged over chunks of :data:`MODEL_STEP_S`.

        Returns:
            (predicted map pose, rotation sent during the last ``L`` seconds [rad]).
        """
        lat = self.latency_s
        t0 = t - lat
        horizon = self._update_trust(t, seen_pose) * self.params.latency_compensation * lat
        t_pred = t0 + horizon
        pose = seen_pose
        unseen_rad = 0.0
        sent = self._sent
        n = len(sent)
        sum_v = sum_w = sum_s = 0.0
        for k in range(n):
            tk, cmd = sent[k]
            tk1 = sent[k + 1][0] if k + 1 < n else t
            lo = max(tk, t0)
            if tk1 <= lo:
                continue
            unseen_rad += cmd.w * (tk1 - lo)
            dur = min(tk1, t_pred) - lo
            if dur <= 0.0:
                continue
            sum_v += cmd.v * dur
            sum_w += cmd.w * dur
            sum_s += dur
            if sum_s >= MODEL_STEP_S:
                pose = self.robot.integrate(pose, Twist(sum_v / sum_s, sum_w / sum_s), sum_s)
                sum_v = sum_w = sum_s = 0.0
        if sum_s > 0.0:
            pose = self.robot.integrate(pose, Twist(sum_v / sum_s, sum_w / sum_s), sum_s)
        self._predictions.append((t + horizon, pose))
        return pose, unseen_rad

    def _update_trust(self, t: float, seen_pose: Pose2D) -> float:
        """Compare the seen pose with the prediction made for this view; return the trust in [0, 1]."""
        preds = self._predictions
        while len(preds) > 1 and preds[1][0] <= t + 1e-9:
            preds.popleft()
        target = 1.0
        if preds and preds[0][0] <= t + 1e-9:
            _, old = preds.popleft()
            err = math.hypot(old.x - seen_pose.x, old.y - seen_pose.y)
            err += 0.3 * abs(math.remainder(old.theta - seen_pose.theta, math.tau))
            target = min(1.0, max(0.0, 2.0 - err / self.params.model_trust_tolerance_m))
        dt = 0.0 if self._t_trust is None else max(0.0, t - self._t_trust)
        self._t_trust = t
        self._trust = min(target, self._trust + 0.5 * dt)
        return self._trust
