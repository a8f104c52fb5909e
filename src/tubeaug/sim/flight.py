"""The 10 Hz closed-loop flight environment (batched, numpy, no images).

One control step: the command u (clipped to U) is held for ``dt`` = 0.1 s while the nonlinear
multirotor (:class:`tubeaug.dynamics.quadrotor.Quadrotor`) flies it through its 100 Hz attitude
loop with 200 Hz RK4 physics, under the episode's wind force. The true state is checked against
X at every physics step; the first violation ends the episode, which then stays frozen at the
violating state. Episodes that reach ``episode_steps`` end with :attr:`Outcome.SUCCESS`.

Reproducibility: every episode owns three generators,
``np.random.default_rng(np.random.SeedSequence([seed, stream]))`` with stream 0 for the initial
perturbation, 1 for the sensing noise and 2 for the wind, and draws its whole noise and wind
sequences at reset. The arithmetic of the simulator is element-wise per vehicle, so an episode's
trajectory is bit-identical whether it runs alone or in a batch, and the same seed gives the same
initial state and noise in every domain.

The batch is stepped with commands for every episode (an ended episode ignores its row)::

    env = FlightEnv(FlightConfig(domain="noise+wind"))
    state = env.reset(seeds, windows[0, 0])
    while not state.done.all():
        state = env.step(u)  # u (B, 3), e.g. from one agent per episode: see sim.loop.rollout
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.quadrotor import AttitudeConfig, Quadrotor
from tubeaug.dynamics.state import NU, NX, OTHER_INDEX, full_to_linear, linear_to_full
from tubeaug.errors import ConfigError, require
from tubeaug.sim.disturbances import (
    Domain,
    NoiseConfig,
    WindConfig,
    check_domain,
    draw_wind_steps,
)
from tubeaug.sim.outcome import InputConstraints, Outcome, StateConstraints

STREAM_INIT = 0
STREAM_NOISE = 1
STREAM_WIND = 2


def episode_rng(seed: int, stream: int) -> np.random.Generator:
    """The generator of one random stream of the episode with this seed."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(stream)]))


def _multiple(long: float, short: float) -> int | None:
    n = int(round(long / short))
    return n if n >= 1 and abs(n * short - long) <= 1e-9 * long else None


@dataclass(frozen=True)
class FlightConfig:
    """Configuration of the flight environment.

    Attributes:
        domain: "noise", "noise+wind" or "dr" (a :class:`~tubeaug.sim.disturbances.Domain`).
        dt: control period Ts [s].
        physics_dt: RK4 step [s]; dt and attitude_dt are integer multiples of it.
        attitude_dt: attitude controller period [s].
        episode_steps: control steps per episode.
        init_position_xy: half-width of the uniform initial perturbation of x and y [m].
        init_position_z: half-width for z [m].
        init_velocity: half-width for each velocity component [m/s].
        init_tilt: half-width for roll and pitch [rad].
        vehicle: vehicle parameters.
        attitude: attitude controller gains.
        constraints: state constraints X (checked on the true state).
        inputs: input constraints U (commands are clipped to them).
        wind: wind process.
        noise: sensing noise.
    """

    domain: Domain = Domain.NOISE
    dt: float = 0.1
    physics_dt: float = 0.005
    attitude_dt: float = 0.01
    episode_steps: int = 300
    init_position_xy: float = 0.2
    init_position_z: float = 0.1
    init_velocity: float = 0.1
    init_tilt: float = 0.03
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    attitude: AttitudeConfig = field(default_factory=AttitudeConfig)
    constraints: StateConstraints = field(default_factory=StateConstraints)
    inputs: InputConstraints = field(default_factory=InputConstraints)
    wind: WindConfig = field(default_factory=WindConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)

    def __post_init__(self) -> None:
        object.__setattr__(self, "domain", check_domain(self.domain))
        require(self.dt > 0, "flight.dt", f"must be positive, got {self.dt}")
        require(self.physics_dt > 0, "flight.physics_dt", "must be positive")
        require(_multiple(self.attitude_dt, self.physics_dt) is not None, "flight.attitude_dt",
                f"must be an integer multiple of physics_dt = {self.physics_dt} s")
        require(_multiple(self.dt, self.attitude_dt) is not None, "flight.dt",
                f"must be an integer multiple of attitude_dt = {self.attitude_dt} s")
        require(_multiple(self.wind.period, self.dt) is not None, "wind.period",
                f"must be an integer multiple of the control period dt = {self.dt} s")
        require(self.episode_steps > 0, "flight.episode_steps", "must be positive")
        for name in ("init_position_xy", "init_position_z", "init_velocity", "init_tilt"):
            require(getattr(self, name) >= 0, f"flight.{name}", "must be >= 0")

    def in_domain(self, domain: str) -> FlightConfig:
        """This configuration in another domain (validated)."""
        return dataclasses.replace(self, domain=check_domain(domain))

    @property
    def init_half_width(self) -> np.ndarray:
        """Half-widths (8,) of the uniform initial perturbation of x = [p, v, roll, pitch]."""
        pxy, pz, v, a = self.init_position_xy, self.init_position_z, self.init_velocity, \
            self.init_tilt
        return np.array([pxy, pxy, pz, v, v, v, a, a])

    @property
    def physics_steps_per_control(self) -> int:
        """RK4 steps per control period."""
        return int(round(self.dt / self.physics_dt))


@dataclass(frozen=True)
class FlightState:
    """What the batch looks like at control step ``step`` (world frame, SI units, rad).

    Attributes:
        step: control steps taken since reset.
        time: step * dt [s].
        s: true full states (B, 13) [p, v, q (w, x, y, z), omega (body)].
        x: true linear states (B, 8) [p, v, roll, pitch].
        o: the expert's noisy measurement (B, 8) o = x + n; the policy's o_other is o[:, 3:8].
        outcome: Outcome codes (B,) int8; RUNNING while an episode goes on.
        done: (B,) True once an episode has ended (failure or success); its state is frozen.
    """

    step: int
    time: float
    s: np.ndarray
    x: np.ndarray
    o: np.ndarray
    outcome: np.ndarray
    done: np.ndarray

    @property
    def o_other(self) -> np.ndarray:
        """The policy's non-image measurement (B, 5): noisy velocity and tilt."""
        return self.o[:, OTHER_INDEX]

    @property
    def batch_size(self) -> int:
        return int(self.s.shape[0])


@dataclass(frozen=True)
class StepResult(FlightState):
    """The batch after one control step, with what was applied during it.

    Attributes:
        u: commands actually applied (B, 3), i.e. clipped to U (zeros for done episodes).
        wind: world force applied during the step (B, 3) [N] (zeros for done episodes).
        failed_at: (B,) physics step, counted from reset, at whose end the failure was detected
            (0: the initial state); -1 for episodes that have not failed.
    """

    u: np.ndarray
    wind: np.ndarray
    failed_at: np.ndarray


class FlightEnv:
    """Batched closed-loop flight environment; see the module docstring.

    Args:
        config: environment configuration.
    """

    def __init__(self, config: FlightConfig | None = None) -> None:
        self.config = config if config is not None else FlightConfig()
        c = self.config
        self.quad = Quadrotor(c.vehicle, c.attitude, physics_dt=c.physics_dt,
                              control_dt=c.attitude_dt)
        self.u_lower, self.u_upper = c.inputs.as_box(c.vehicle)
        self._n_phys = c.physics_steps_per_control
        self._wind_steps = int(round(c.wind.period / c.dt))
        self._wind_range = c.wind.magnitude_range(c.domain, c.vehicle.weight)
        self._state: FlightState | None = None
        self._seeds: tuple[int, ...] = ()

    @property
    def seeds(self) -> tuple[int, ...]:
        """The episode seeds of the current batch, in batch order."""
        return self._seeds

    @property
    def state(self) -> FlightState:
        """The latest state (after reset or step)."""
        if self._state is None:
            raise ConfigError("env", "call reset() before using the environment")
        return self._state

    def reset(self, seeds: Sequence[int], x0_ref: np.ndarray) -> FlightState:
        """Start one episode per seed from x0_ref plus a seeded uniform perturbation.

        Args:
            seeds: one non-negative integer seed per episode (the batch size B = len(seeds)).
            x0_ref: reference start state x_des(0), (8,) or (B, 8).

        Returns:
            The initial state; an episode whose initial state is outside X is done at once.
        """
        c = self.config
        seeds = [int(v) for v in seeds]
        require(len(seeds) > 0, "seeds", "need at least one episode seed")
        require(all(v >= 0 for v in seeds), "seeds", "seeds must be non-negative integers")
        b = len(seeds)
        x_ref = np.broadcast_to(np.asarray(x0_ref, dtype=float), (b, NX))
        n_seg = -(-c.episode_steps // self._wind_steps)
        half = c.init_half_width
        pert = np.empty((b, NX))
        self._noise = np.empty((b, c.episode_steps + 1, NX))
        self._wind = np.empty((b, n_seg, 3))
        for i, seed in enumerate(seeds):
            pert[i] = episode_rng(seed, STREAM_INIT).uniform(-1.0, 1.0, NX) * half
            self._noise[i] = c.noise.sample(episode_rng(seed, STREAM_NOISE), c.episode_steps + 1)
            self._wind[i] = draw_wind_steps(episode_rng(seed, STREAM_WIND), n_seg,
                                            self._wind_range)
        self._seeds = tuple(seeds)
        self._s = linear_to_full(x_ref + pert)
        self._x = full_to_linear(self._s)
        self._o = self._x + self._noise[:, 0]
        self._outcome = c.constraints.check(self._s)
        self._done = self._outcome != Outcome.RUNNING
        self._failed_at = np.where(self._done, 0, -1).astype(np.int64)
        self._step = 0
        self._state = FlightState(**self._fields())
        return self._state

    def clip_command(self, u: np.ndarray) -> np.ndarray:
        """u (B, 3) with non-finite entries replaced by hover (0) and clipped to U."""
        u = np.array(u, dtype=float).reshape(-1, NU)
        u[~np.isfinite(u)] = 0.0
        return np.clip(u, self.u_lower, self.u_upper)

    def step(self, u: np.ndarray) -> StepResult:
        """Apply commands u (B, 3) for one control period; see the module docstring."""
        c = self.config
        st = self.state
        require(self._step < c.episode_steps, "env",
                f"the episode ended after {c.episode_steps} steps; call reset()")
        u = self.clip_command(u)
        require(u.shape[0] == st.batch_size, "u",
                f"expected ({st.batch_size}, 3) commands, got {u.shape[0]} rows")
        k = self._step
        idx = np.flatnonzero(~self._done)
        u[self._done] = 0.0
        wind = np.zeros((st.batch_size, 3))
        if idx.size:
            wind[idx] = self._wind[idx, k // self._wind_steps]
            with np.errstate(over="ignore", invalid="ignore"):
                s_end, subs = self.quad.integrate(self._s[idx], u[idx], wind[idx], self._n_phys)
                codes = c.constraints.check(subs)
                bad = codes != Outcome.RUNNING
                failed = bad.any(axis=1)
                first = np.argmax(bad, axis=1)
                f = np.flatnonzero(failed)
                s_end[f] = subs[f, first[f]]
                self._outcome[idx[f]] = codes[f, first[f]]
                self._done[idx[f]] = True
                self._failed_at[idx[f]] = k * self._n_phys + first[f] + 1
                self._s[idx] = s_end
                self._x[idx] = full_to_linear(s_end)
                self._o[idx] = self._x[idx] + self._noise[idx, k + 1]
        self._step = k + 1
        if self._step == c.episode_steps:
            finished = ~self._done
            self._outcome[finished] = Outcome.SUCCESS
            self._done[:] = True
        result = StepResult(**self._fields(), u=u, wind=wind, failed_at=self._failed_at.copy())
        self._state = result
        return result

    def _fields(self) -> dict:
        return dict(step=self._step, time=self._step * self.config.dt, s=self._s.copy(),
                    x=self._x.copy(), o=self._o.copy(), outcome=self._outcome.copy(),
                    done=self._done.copy())
