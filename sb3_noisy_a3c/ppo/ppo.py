"""NoisyPPO: SB3's PPO with NoisyNet policies, and averaged-gradient parallel learners."""

from __future__ import annotations

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, RolloutBufferSamples
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

from sb3_noisy_a3c.noisy_algorithm import NoisyAlgorithmMixin
from sb3_noisy_a3c.parallel import (
    LearnArgs,
    check_parallel_options,
    learn_parallel,
    wants_parallel,
)
from sb3_noisy_a3c.policies import NoisyActorCriticCnnPolicy, NoisyActorCriticPolicy, NoisyMultiInputActorCriticPolicy

SelfNoisyPPO = TypeVar("SelfNoisyPPO", bound="NoisyPPO")

#: NoisyPPO's parallel update modes: Hogwild does not fit PPO (below)
PPO_UPDATE_MODES: tuple[str, ...] = ("averaged",)


def _check_ppo_update(update: str) -> None:
    if update == "async":
        raise ValueError(
            "NoisyPPO does not support update='async': a Hogwild worker pulls the shared weights once per "
            "rollout, so PPO's later epochs would compute their probability ratios on stale weights; "
            "use update='averaged' (every epoch's minibatch gradients averaged over the learners)"
        )


class NoisyPPO(NoisyAlgorithmMixin, PPO):
    """
    Proximal Policy Optimization with NoisyNet exploration.

    The noise is drawn once per rollout and held fixed through every epoch of that rollout's
    update, so the probability ratio compares the same perturbed network before and after. With
    ``noise_resample="step"`` every sample is evaluated under the draw of its own step, for the same reason.

    With ``n_workers=K > 1``, K learners (each with its own environments and noise sample) average the
    gradient of every minibatch of every epoch before clipping and stepping, as NoisyA3C's
    ``update="averaged"`` does for its one gradient per rollout; the replicas stay identical.

    :param policy: Policy name (``NoisyMlpPolicy``, ``NoisyCnnPolicy``, ``NoisyMultiInputPolicy``,
        or SB3's names) or class
    :param env: The environment to learn from (if registered in Gymnasium, can be str)
    :param args: PPO's positional arguments, in PPO's order
    :param noise_resample: ``"rollout"`` or ``"step"`` (see :class:`~sb3_noisy_a3c.NoisyA3C`)
    :param n_workers: Number of learner processes K; 1 is SB3's single-process learner
    :param update: ``"averaged"`` (the only mode: ``"async"`` is refused, see the error's text)
    :param worker_threads: Torch threads per learner process (default: the cores divided by K)
    :param worker_envs: ``"split"``, ``"copy"`` or ``"auto"``, as for :class:`~sb3_noisy_a3c.NoisyA3C`.
        A split shares out the minibatches too (``batch_size / K`` per learner, so each averaged
        minibatch gradient is over ``batch_size`` samples), which needs ``batch_size`` to be a multiple of K
    :param lr_scaling: ``"none"``, ``"linear"`` or ``"sqrt"``: the learning rate of averaged learners on
        copies of the envs follows their K-times larger minibatches, as for :class:`~sb3_noisy_a3c.NoisyA3C`
    :param kwargs: PPO's keyword arguments (``learning_rate``, ``n_steps``, ``policy_kwargs`` ...)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "NoisyMlpPolicy": NoisyActorCriticPolicy,
        "NoisyCnnPolicy": NoisyActorCriticCnnPolicy,
        "NoisyMultiInputPolicy": NoisyMultiInputActorCriticPolicy,
        **PPO.policy_aliases,
    }
    #: Averaged with every minibatch's gradients, so that the ``target_kl`` early stop is decided
    #: identically by every learner (a learner leaving the epoch loop alone would deadlock the others)
    gradient_statistics: ClassVar[tuple[str, ...]] = ("approx_kl",)
    learns_on_step_noise: ClassVar[bool] = True

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str,
        *args: Any,
        noise_resample: str = "rollout",
        n_workers: int = 1,
        update: str = "averaged",
        worker_threads: int | None = None,
        worker_envs: str = "copy",
        lr_scaling: str = "none",
        **kwargs: Any,
    ) -> None:
        policy_kwargs = kwargs["policy_kwargs"] = dict(kwargs.get("policy_kwargs") or {})  # not the caller's dict
        _check_ppo_update(update)
        self._init_noisy_options(
            env, policy_kwargs, noise_resample, n_workers, update, worker_threads, worker_envs, lr_scaling, PPO_UPDATE_MODES
        )
        setup = kwargs.pop("_init_setup_model", True)
        super().__init__(policy, env, *args, _init_setup_model=False, **kwargs)  # type: ignore[misc]
        self._check_learners_can_start(policy)
        if setup:
            self._setup_model()

    def _learner_overrides(self, n_workers: int) -> tuple[dict[str, Any], str | None]:
        """Each learner of a split takes ``batch_size / K`` of every minibatch."""
        if self.batch_size % n_workers != 0:
            return {}, f"batch_size={self.batch_size} is not a multiple of n_workers={n_workers}"
        return {"batch_size": self.batch_size // n_workers}, None

    def _compute_loss(
        self, data: RolloutBufferSamples, clip_range: float, clip_range_vf: float | None
    ) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """
        PPO's clipped loss on one minibatch (SB3's ``PPO.train``, the same operations in the same order).

        :param data: The minibatch
        :param clip_range: Current clip range of the probability ratio
        :param clip_range_vf: Current clip range of the value function, or None
        :return: The loss and its terms: ``policy_gradient_loss``, ``value_loss``, ``entropy_loss``,
            ``clip_fraction`` and ``approx_kl`` (the last two without gradient)
        """
        actions = data.actions
        if isinstance(self.action_space, spaces.Discrete):
            actions = data.actions.long().flatten()
        # The noise that chose the actions is in place: the ratio compares the same perturbed network
        values, log_prob, entropy = self.policy.evaluate_actions(data.observations, actions)
        values = values.flatten()
        advantages = data.advantages
        # Normalization does not make sense if mini batchsize == 1, see SB3's issue #325
        if self.normalize_advantage and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)

        ratio = th.exp(log_prob - data.old_log_prob)
        policy_loss_1 = advantages * ratio
        policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
        policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
        clip_fraction = th.mean((th.abs(ratio - 1) > clip_range).float())

        if clip_range_vf is None:
            values_pred = values
        else:
            values_pred = data.old_values + th.clamp(values - data.old_values, -clip_range_vf, clip_range_vf)
        value_loss = F.mse_loss(data.returns, values_pred)
        entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
        loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss

        # The approximate reverse KL of SB3's early stop (its issue #417, Schulman's k3 estimator)
        with th.no_grad():
            log_ratio = log_prob - data.old_log_prob
            approx_kl = th.mean((th.exp(log_ratio) - 1) - log_ratio)
        terms = {
            "policy_gradient_loss": policy_loss,
            "value_loss": value_loss,
            "entropy_loss": entropy_loss,
            "clip_fraction": clip_fraction,
            "approx_kl": approx_kl,
        }
        return loss, terms

    def train(self) -> None:
        """
        PPO's update on the collected rollout: ``n_epochs`` passes of minibatch steps.

        With one learner this is SB3's ``PPO.train`` (same operations, same order, same results), split
        so that :meth:`_compute_loss` can be overridden. With parallel learners every minibatch's
        gradient and KL estimate are averaged over the learners before the early-stop decision and
        the clipping, so every learner takes the same steps.
        """
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]

        entropy_losses: list[float] = []
        pg_losses: list[float] = []
        value_losses: list[float] = []
        clip_fractions: list[float] = []
        continue_training = True
        for epoch in range(self.n_epochs):
            approx_kl_divs: list[Any] = []
            for rollout_data, noise in self._rollout_batches(self.batch_size):
                with noise:  # noise_resample="step": each sample under the draw that chose its action
                    loss, terms = self._compute_loss(rollout_data, clip_range, clip_range_vf)
                pg_losses.append(terms["policy_gradient_loss"].item())
                clip_fractions.append(terms["clip_fraction"].item())
                value_losses.append(terms["value_loss"].item())
                entropy_losses.append(terms["entropy_loss"].item())
                approx_kl_div: Any = terms["approx_kl"].cpu().numpy()

                if self._parallel is not None:
                    self.policy.optimizer.zero_grad()
                    loss.backward()
                    params = list(self.policy.parameters())
                    reduced = self._parallel.reduce_gradients(params, (float(approx_kl_div),))
                    if reduced.stopped:
                        return  # another learner announced the end of training
                    approx_kl_div = reduced.means[0]  # all learners' minibatches: one decision below
                approx_kl_divs.append(approx_kl_div)

                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break

                if self._parallel is None:
                    self.policy.optimizer.zero_grad()
                    loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)  # after the averaging
                self._optimizer_step()

            self._n_updates += 1
            if not continue_training:
                break

        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())
        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_var)
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if self.clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)
        self._record_noise()

    def _optimizer_step(self) -> None:
        """The optimizer step: the replica's own (SB3's), or through the parallel context."""
        if self._parallel is not None:
            self._parallel.optimizer_step(self.policy.optimizer, list(self.policy.parameters()))
            return
        self.policy.optimizer.step()

    def learn(
        self: SelfNoisyPPO,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "PPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfNoisyPPO:
        """
        Train for ``total_timesteps`` env steps (of all learners together when ``n_workers > 1``).

        :param total_timesteps: Env steps to train for
        :param callback: SB3 callback(s), run by the main learner
        :param log_interval: Rollouts between two log dumps
        :param tb_log_name: TensorBoard run name
        :param reset_num_timesteps: Start the step count from zero
        :param progress_bar: Show SB3's progress bar
        """
        if not wants_parallel(self):
            return self._learn_in_process(
                total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar
            )
        _check_ppo_update(self.update)  # a model loaded with update="async" skipped the constructor
        check_parallel_options(self.n_workers, self.update, self.worker_threads, PPO_UPDATE_MODES)
        args = LearnArgs(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
        learn_parallel(self, args)
        return self

    def _learn_in_process(
        self: SelfNoisyPPO,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int | None = 1,
        tb_log_name: str = "PPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfNoisyPPO:
        """SB3's learning loop in this process (one learner, or one of K with ``_parallel`` set)."""
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,  # type: ignore[arg-type]
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_parallel"]
