"""NoisyA3C: advantage actor-critic with NoisyNet exploration and generalised advantage estimation."""

from __future__ import annotations

import io
import pathlib
from typing import Any, ClassVar, TypeVar

import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import (
    ActorCriticCnnPolicy,
    ActorCriticPolicy,
    BasePolicy,
    MultiInputActorCriticPolicy,
)
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, RolloutBufferSamples, Schedule
from stable_baselines3.common.utils import explained_variance
from stable_baselines3.common.vec_env import VecEnv
from torch.nn import functional as F

from sb3_noisy_a3c.a3c.pipeline import collect_rollouts_pipelined, supports_pipeline
from sb3_noisy_a3c.common.validation import check_choice, check_int, check_positive, check_probability
from sb3_noisy_a3c.noisy_algorithm import NoisyAlgorithmMixin
from sb3_noisy_a3c.parallel import (
    LearnArgs,
    check_parallel_options,
    learn_parallel,
    wants_parallel,
)
from sb3_noisy_a3c.parallel.processes import deferred_sigint
from sb3_noisy_a3c.policies import NoisyActorCriticCnnPolicy, NoisyActorCriticPolicy, NoisyMultiInputActorCriticPolicy

SelfNoisyA3C = TypeVar("SelfNoisyA3C", bound="NoisyA3C")

ADVANTAGES: tuple[str, ...] = ("gae", "nstep")
ADVANTAGE_NORMS: tuple[str | bool, ...] = ("running", "batch", False)


class NonFiniteLossError(FloatingPointError):
    """A loss or gradient became NaN or infinite; the weights are those before the failed update."""


def _check_update_arguments(
    learning_rate: float | Schedule,
    n_steps: int,
    gamma: float,
    vf_coef: float,
    ent_coef: float,
    max_grad_norm: float,
    sde_sample_freq: int,
) -> None:
    """
    A ValueError, before anything is built, for settings of the update SB3 would take or assert on (see
    :class:`NoisyA3C` for each argument).

    :param learning_rate: A positive float, or a schedule
    :param n_steps: Steps per environment per update, >= 1
    :param gamma: Discount factor in [0, 1]
    :param vf_coef: Coefficient of the value loss, >= 0
    :param ent_coef: Coefficient of the entropy loss, >= 0
    :param max_grad_norm: Gradient clipping norm, > 0
    :param sde_sample_freq: gSDE's resampling period, >= -1
    """
    check_int("n_steps", n_steps)
    check_probability("gamma", gamma)
    if not callable(learning_rate):
        check_positive("learning_rate", learning_rate)
    check_positive("vf_coef", vf_coef, allow_zero=True)
    check_positive("ent_coef", ent_coef, allow_zero=True)
    check_positive("max_grad_norm", max_grad_norm)
    if isinstance(sde_sample_freq, bool) or not isinstance(sde_sample_freq, int) or sde_sample_freq < -1:
        raise ValueError(f"sde_sample_freq must be an int >= -1 (-1: once per rollout), got {sde_sample_freq!r}")


class NoisyA3C(NoisyAlgorithmMixin, A2C):
    """
    Advantage actor-critic with NoisyNet exploration and the paper's "new advantage function".

    Paper: Sec. III-B. Losses of Eq. (10) (value), (11) (policy), (14) (entropy), summed as in
    Eq. (15); advantages by generalised advantage estimation, Eq. (12)-(13). The paper also uses
    lambda 0.95, standardises the advantages and weights the entropy by 0.01; the constructor's
    defaults do none of these (as SB3's A2C): with them, learning stalled or was less stable on tasks
    nobody tuned. The presets (:mod:`sb3_noisy_a3c.presets`) keep the paper's settings. With ``advantage="nstep"`` and a plain
    policy this is the standard A3C update of Mnih et al. (2016) (n-step returns, no noise).
    One process here; the update is split into loss, gradient reduction and optimizer step so that
    parallel learners can reduce gradients.

    :param policy: Policy name (``NoisyMlpPolicy``, ``NoisyCnnPolicy``, ``NoisyMultiInputPolicy``,
        or SB3's ``MlpPolicy``/``CnnPolicy``/``MultiInputPolicy`` for no noise) or class
    :param env: The environment to learn from (if registered in Gymnasium, can be str)
    :param learning_rate: Learning rate, a float or a schedule of the remaining progress (1 to 0)
    :param n_steps: Steps per environment per update (the "n" of n-step returns);
        the batch is ``n_steps * n_envs``
    :param gamma: Discount factor
    :param gae_lambda: lambda of GAE(gamma, lambda), Eq. (12); ``None`` means 1.0 (SB3 A2C's: with
        ``n_steps=5`` it learned more stably than 0.95, see docs/modules/noisy_a3c.md, "Defaults"; the GAE
        presets keep the paper's 0.95)
    :param ent_coef: Coefficient of the entropy loss, Eq. (14). 0 by default (as SB3's A2C, and as
        NoisyNet-A3C, whose noise replaces the entropy bonus): with 0.01 the README's example ended
        near-uniform on 5 of 5 seeds (see docs/modules/noisy_a3c.md, "Defaults"); the presets keep 0.01
    :param vf_coef: Coefficient of the value loss, Eq. (10)
    :param max_grad_norm: Gradient clipping norm
    :param rms_prop_eps: RMSprop epsilon
    :param use_rms_prop: RMSprop (A3C's optimizer) if True, else Adam
    :param advantage: ``"gae"`` (the paper's new advantage: GAE) or ``"nstep"``
        (the standard A3C advantage R_t - V(s_t) with n-step returns)
    :param normalize_advantage: How the advantages are standardised before Eq. (11):
        ``"running"`` divides them by their running root-mean-square (an exponential average over
        updates, ``advantage_ema``), which keeps each batch's scale relative to the recent ones;
        ``"batch"`` (or ``True``) is SB3's per-batch (A - mean) / std; ``False`` leaves them as they
        are. Default ``False`` (SB3 A2C's), safe on tasks nobody tuned; the paper's variants (the presets)
        standardise (``"running"``)
    :param advantage_ema: Decay of the running root-mean-square of ``normalize_advantage="running"``
    :param noise_resample: ``"rollout"`` (one noise sample per rollout, held for its update) or
        ``"step"`` (a new sample before every environment step; the rollout keeps every draw and the
        update evaluates each sample under the draw that chose its action, so acting and learning use
        the same noise)
    :param n_workers: Number of learner processes K; 1 is the single-process learner.
        Paper: Sec. III-B, Fig. 3 and 5
    :param update: How K > 1 learners combine their gradients: ``"averaged"`` (the paper's
        average-gradient parallelisation over ``torch.distributed``: every learner steps with the
        mean gradient, the weights stay identical) or ``"async"`` (the original A3C: Hogwild updates
        of a model in shared memory, CPU only)
    :param worker_threads: Torch threads per learner process (default: the cores divided by K)
    :param worker_envs: How K > 1 learners get their environments: ``"copy"`` (the default, the
        paper's layout: every learner steps a copy of all ``n_envs`` envs, so the global batch is K times
        one learner's), ``"split"`` (the model's envs are shared out, ``n_envs / K`` per learner, so an
        averaged update sees the same ``n_steps * n_envs`` samples as one learner's) or ``"auto"``
        (split when the envs can be split evenly, else copy). On CartPole-v1 here neither made two
        learners reach the threshold sooner than one (docs/modules/parallel.md, "Splitting the envs")
    :param lr_scaling: How the learning rate follows the global batch of ``update="averaged"`` learners
        on copies of the envs (K times one learner's): ``"none"`` (the paper's: the rate of one learner),
        ``"linear"`` (K times the rate) or ``"sqrt"`` (sqrt(K) times). A split's batch is one learner's and
        a Hogwild learner steps on its own rollout: neither is scaled. Measured in docs/modules/parallel.md
    :param pipeline: Overlap env stepping with the forward passes when the env steps in two groups
        (:func:`~sb3_noisy_a3c.make_atari_vec_env`'s default), acting for one group while the other
        steps; the rollout then uses half the torch threads (see :mod:`sb3_noisy_a3c.a3c.pipeline`)
    :param use_sde: Generalized State-Dependent Exploration (gSDE) for Box actions, as in SB3's A2C.
        With a noisy policy the noisy action head gives the mean and gSDE adds its state-dependent
        action noise to it (two exploration mechanisms; the noisy heads alone are NoisyNet-A3C)
    :param sde_sample_freq: With gSDE, draw a new exploration matrix every this many steps
        (-1: only at the start of each rollout)
    :param rollout_buffer_class: Rollout buffer class (default: SB3's RolloutBuffer)
    :param rollout_buffer_kwargs: Keyword arguments of the rollout buffer
    :param stats_window_size: Episodes averaged in the rollout logs
    :param tensorboard_log: TensorBoard log folder (None: no TensorBoard)
    :param policy_kwargs: Policy arguments, e.g. ``noise_type``, ``noise_init``, ``sigma_init``,
        ``noisy_extractor``, ``net_arch`` (see :class:`~sb3_noisy_a3c.policies.NoisyActorCriticPolicy`)
    :param verbose: 0 silent, 1 info, 2 debug
    :param seed: Seed of the random generators (environments, torch, numpy, noise)
    :param device: Torch device (``cpu``, ``cuda``, ``auto``)
    :param _init_setup_model: Build the networks now
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "NoisyMlpPolicy": NoisyActorCriticPolicy,
        "NoisyCnnPolicy": NoisyActorCriticCnnPolicy,
        "NoisyMultiInputPolicy": NoisyMultiInputActorCriticPolicy,
        "MlpPolicy": ActorCriticPolicy,
        "CnnPolicy": ActorCriticCnnPolicy,
        "MultiInputPolicy": MultiInputActorCriticPolicy,
    }
    #: Scalars averaged with the gradients by parallel learners (none: Eq. (15) needs no common decision)
    gradient_statistics: ClassVar[tuple[str, ...]] = ()
    learns_on_step_noise: ClassVar[bool] = True

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 7e-4,
        n_steps: int = 5,
        gamma: float = 0.99,
        gae_lambda: float | None = None,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        rms_prop_eps: float = 1e-5,
        use_rms_prop: bool = True,
        advantage: str = "gae",
        normalize_advantage: bool | str = False,
        advantage_ema: float = 0.99,
        noise_resample: str = "rollout",
        n_workers: int = 1,
        update: str = "averaged",
        worker_threads: int | None = None,
        worker_envs: str = "copy",
        lr_scaling: str = "none",
        pipeline: bool = True,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        rollout_buffer_class: type[RolloutBuffer] | None = None,
        rollout_buffer_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        # Validate before SB3 builds environments and networks
        gae_lambda, normalize_advantage = self._init_advantage_options(
            advantage, gae_lambda, normalize_advantage, advantage_ema
        )
        _check_update_arguments(learning_rate, n_steps, gamma, vf_coef, ent_coef, max_grad_norm, sde_sample_freq)
        # a copy: SB3 adds its optimizer to policy_kwargs, which would leak into the caller's dict
        policy_kwargs = dict(policy_kwargs or {})
        self._init_noisy_options(
            env, policy_kwargs, noise_resample, n_workers, update, worker_threads, worker_envs, lr_scaling
        )
        self.pipeline = pipeline

        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            rms_prop_eps=rms_prop_eps,
            use_rms_prop=use_rms_prop,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            rollout_buffer_class=rollout_buffer_class,
            rollout_buffer_kwargs=rollout_buffer_kwargs,
            normalize_advantage=bool(normalize_advantage),
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.normalize_advantage = normalize_advantage  # type: ignore[assignment]  # a mode, not a flag
        self._check_learners_can_start(policy)
        if _init_setup_model:
            self._setup_model()

    def _init_advantage_options(
        self, advantage: str, gae_lambda: float | None, normalize_advantage: bool | str, advantage_ema: float
    ) -> tuple[float, str | bool]:
        """
        Check and keep the advantage settings (Eq. 12-13 and the standardisation before Eq. 11).

        :param advantage: ``"gae"`` or ``"nstep"``
        :param gae_lambda: lambda of GAE, or None for 1.0
        :param normalize_advantage: ``"running"``, ``"batch"`` (or True) or False
        :param advantage_ema: Decay of the running root-mean-square of ``"running"``
        :return: ``gae_lambda`` and ``normalize_advantage`` as the update uses them (1.0 for None, ``"batch"`` for True)
        """
        check_choice("advantage", advantage, ADVANTAGES)
        if gae_lambda is None:
            gae_lambda = 1.0
        check_probability("gae_lambda", gae_lambda)
        if advantage == "nstep" and gae_lambda != 1.0:
            raise ValueError(f"advantage='nstep' uses n-step returns (gae_lambda=1.0), got gae_lambda={gae_lambda}")
        if normalize_advantage is True:
            normalize_advantage = "batch"
        if normalize_advantage not in ADVANTAGE_NORMS:
            raise ValueError(
                f"Unknown normalize_advantage {normalize_advantage!r}; accepted values: "
                f"{', '.join(map(repr, ADVANTAGE_NORMS))} (True means 'batch')"
            )
        if not (isinstance(advantage_ema, float) and 0.0 <= advantage_ema < 1.0):
            raise ValueError(f"advantage_ema must be a float in [0, 1), got {advantage_ema!r}")
        self.advantage = advantage
        self.advantage_ema = advantage_ema
        self._advantage_sq_avg = 0.0  # running mean of A^2, bias-corrected by the update count
        self._advantage_avg_updates = 0
        return gae_lambda, normalize_advantage

    def _learner_overrides(self, n_workers: int) -> tuple[dict[str, Any], str | None]:
        """Nothing to share out but the envs: one update per rollout, of the whole rollout."""
        return {}, None

    # --- one update, as the paper writes it --------------------------------------------
    def _compute_loss(self, data: RolloutBufferSamples) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """
        The total loss of Eq. (15) on one rollout, with its terms.

        :param data: The whole rollout (one batch)
        :return: The loss and a dict of its terms for logging
        """
        actions = data.actions
        if isinstance(self.action_space, spaces.Discrete):
            actions = actions.long().flatten()
        # The noise that chose the actions is in place (the rollout's draw, or each step's): same policy as when acting
        values, log_prob, entropy = self.policy.evaluate_actions(data.observations, actions)
        values = values.flatten()

        # Eq. (12)-(13): GAE(gamma, lambda) from SB3's RolloutBuffer (lambda = 1: n-step returns)
        advantages = data.advantages
        advantages = self._standardise(advantages)

        policy_loss = -(advantages * log_prob).mean()  # Eq. (11)
        value_loss = F.mse_loss(data.returns, values)  # Eq. (10), q estimated by the lambda-return
        # Eq. (14): minus the entropy; estimated from the log-probabilities without a closed form
        entropy_loss = -th.mean(entropy) if entropy is not None else th.mean(log_prob)
        loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss  # Eq. (15)
        terms = {"policy_loss": policy_loss, "value_loss": value_loss, "entropy_loss": entropy_loss, "loss": loss}
        return loss, terms

    def _standardise(self, advantages: th.Tensor) -> th.Tensor:
        """
        Standardise the advantages ("reduce variance ... by standardizing", Sec. III-B).

        :param advantages: GAE advantages of the rollout
        :return: The advantages used in the policy loss, Eq. (11)
        """
        mode = self.normalize_advantage
        if mode == "batch" and advantages.numel() > 1:
            return (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        if mode == "running":
            # A per-batch std rescales a well-fitted critic's small residuals to unit size and makes
            # large, noisy policy steps; a running scale keeps small advantages small.
            decay = self.advantage_ema
            self._advantage_avg_updates += 1
            self._advantage_sq_avg = decay * self._advantage_sq_avg + (1 - decay) * advantages.pow(2).mean().item()
            rms = (self._advantage_sq_avg / (1 - decay**self._advantage_avg_updates)) ** 0.5
            return advantages / (rms + 1e-8)
        return advantages

    def _reduce_gradients(self) -> bool:
        """
        Combine gradients across learners before the step (the all-reduce of ``update="averaged"``).

        :return: True if the learners agreed to stop (no step is taken)
        """
        if self._parallel is None:
            return False
        return self._parallel.reduce_gradients(list(self.policy.parameters())).stopped

    def _optimizer_step(self) -> None:
        """The optimizer step: the replica's own, or the shared model's in ``update="async"``."""
        if self._parallel is not None:
            self._parallel.optimizer_step(self.policy.optimizer, list(self.policy.parameters()))
            return
        with deferred_sigint():  # a Ctrl-C never leaves half-updated weights
            self.policy.optimizer.step()

    def _raise_non_finite(self, what: str, terms: dict[str, th.Tensor]) -> None:
        detail = ", ".join(f"{k}={v.item():.4g}" for k, v in terms.items())
        raise NonFiniteLossError(
            f"{type(self).__name__}: {what} is not finite at update {self._n_updates + 1} "
            f"(timestep {self.num_timesteps}; {detail}). The weights are those before this update, "
            "so the model can still be saved. Check the environment's observations and rewards for "
            "NaN/inf, or lower learning_rate / raise max_grad_norm clipping."
        )

    def train(self) -> None:
        """One gradient step on the collected rollout (Eq. 15)."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

        data, noise = next(self._rollout_batches(batch_size=None))
        with noise:  # noise_resample="step": each sample under the draw that chose its action
            loss, terms = self._compute_loss(data)
        if not th.isfinite(loss):
            self._raise_non_finite("the loss", terms)

        self.policy.optimizer.zero_grad()
        loss.backward()
        if self._reduce_gradients():
            return  # another learner announced the end of training
        grad_norm = th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
        if not th.isfinite(grad_norm):
            self.policy.optimizer.zero_grad()
            self._raise_non_finite("the gradient norm", {**terms, "grad_norm": grad_norm})
        self._optimizer_step()
        self._n_updates += 1

        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/explained_variance", explained_var)
        for key in ("entropy_loss", "policy_loss", "value_loss", "loss"):
            self.logger.record(f"train/{key}", terms[key].item())
        self.logger.record("train/grad_norm", grad_norm.item())
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())
        self._record_noise()

    def learn(
        self: SelfNoisyA3C,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 100,
        tb_log_name: str = "NoisyA3C",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfNoisyA3C:
        """
        Train for ``total_timesteps`` env steps (of all learners together when ``n_workers > 1``).

        :param total_timesteps: Env steps to train for
        :param callback: SB3 callback(s), run by the main learner
        :param log_interval: Updates between two log dumps
        :param tb_log_name: TensorBoard run name
        :param reset_num_timesteps: Start the step count from zero
        :param progress_bar: Show SB3's progress bar
        """
        if not wants_parallel(self):
            return self._learn_in_process(
                total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar
            )
        check_parallel_options(self.n_workers, self.update, self.worker_threads)
        args = LearnArgs(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
        learn_parallel(self, args)
        return self

    def _learn_in_process(
        self: SelfNoisyA3C,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int | None = 100,
        tb_log_name: str = "NoisyA3C",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfNoisyA3C:
        """SB3's learning loop in this process (one learner, or one of K with ``_parallel`` set)."""
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,  # type: ignore[arg-type]
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _rollout_loop(self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int) -> bool:
        if not (self.pipeline and supports_pipeline(env)) or self.use_sde:  # the pipeline does not resample gSDE
            return super()._rollout_loop(env, callback, rollout_buffer, n_rollout_steps)
        threads = th.get_num_threads()
        # the two halves of the work (network, C++ emulators) run side by side: half the threads each
        th.set_num_threads(max(1, threads // 2))
        try:
            return collect_rollouts_pipelined(self, env, callback, rollout_buffer, n_rollout_steps)  # type: ignore[arg-type]
        finally:
            th.set_num_threads(threads)

    @classmethod
    def load(
        cls: type[SelfNoisyA3C],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfNoisyA3C:
        """
        Load a saved model (SB3's ``load``; see :meth:`~stable_baselines3.common.base_class.BaseAlgorithm.load`).

        ``policy_kwargs``, if given, must equal the stored ones, as in SB3, except that the optimizer
        entries the constructor adds itself (RMSprop, ``use_rms_prop=True``) may be left out: the
        dict the model was built with is accepted. The constructor copies that dict, so (unlike
        SB3's A2C) it never receives those entries.

        :param path: Path of the zip file (or a file-like object)
        :param env: Environment to attach (None: the model cannot learn until one is set)
        :param device: Torch device
        :param custom_objects: Objects to substitute when deserialising
        :param print_system_info: Print the saving and the current system's information
        :param force_reset: Reset the environment before the next ``learn``
        :param kwargs: Attributes to set on the loaded model (``policy_kwargs`` is compared, not set)
        :return: The loaded model
        """
        given = kwargs.pop("policy_kwargs", None)
        model = super().load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs)
        if given is not None and given != model.policy_kwargs and given != _without_added_optimizer(model.policy_kwargs):
            raise ValueError(
                f"The specified policy kwargs do not equal the stored policy kwargs. "
                f"Stored kwargs: {model.policy_kwargs}, specified kwargs: {given}"
            )
        return model

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_parallel"]


def _without_added_optimizer(policy_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``policy_kwargs`` less the RMSprop entries that A2C's constructor adds when the caller gave no optimizer."""
    optimizer_kwargs = policy_kwargs.get("optimizer_kwargs")
    added = (
        policy_kwargs.get("optimizer_class") is th.optim.RMSprop
        and isinstance(optimizer_kwargs, dict)
        and set(optimizer_kwargs) == {"alpha", "eps", "weight_decay"}
        and optimizer_kwargs["alpha"] == 0.99
        and optimizer_kwargs["weight_decay"] == 0
    )
    if not added:
        return policy_kwargs
    return {k: v for k, v in policy_kwargs.items() if k not in ("optimizer_class", "optimizer_kwargs")}
