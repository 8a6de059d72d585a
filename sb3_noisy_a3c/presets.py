"""Named variants of the paper's experiments (Sec. IV, Fig. 7-8, Table III)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

#: Policy keyword arguments that only noisy policies accept
NOISY_POLICY_KEYS: frozenset[str] = frozenset(
    {
        "noise_type",
        "noise_init",
        "sigma_init",
        "negative_slope",
        "mu_init",
        "noisy_action_net",
        "noisy_value_net",
        "noisy_extractor",
    }
)


@dataclass(frozen=True)
class Preset:
    """
    One variant of the algorithm: which noise, which advantage.

    :param name: The preset's name (``--preset`` on the command line)
    :param description: What the paper calls it
    :param noisy: Whether the policy has NoisyNet heads
    :param advantage: ``"gae"`` (the new advantage function) or ``"nstep"`` (standard A3C)
    :param update: How K > 1 learners combine gradients: ``"async"`` (the original A3C, Hogwild) or
        ``"averaged"`` (the paper's average-gradient parallelisation); with one learner both are the same
    :param policy_kwargs: Noise settings passed to the noisy policy
    """

    name: str
    description: str
    noisy: bool
    advantage: str
    update: str
    policy_kwargs: dict[str, Any] = field(default_factory=dict)

    def policy_name(self, kind: str = "Mlp") -> str:
        """
        The registered policy name for a network kind.

        :param kind: ``"Mlp"``, ``"Cnn"`` or ``"MultiInput"``
        """
        if kind not in ("Mlp", "Cnn", "MultiInput"):
            raise ValueError(f"Unknown policy kind {kind!r}; accepted values: Mlp, Cnn, MultiInput")
        return f"{'Noisy' if self.noisy else ''}{kind}Policy"

    def algorithm_kwargs(self) -> dict[str, Any]:
        """
        Keyword arguments of :class:`~sb3_noisy_a3c.NoisyA3C` that define this variant, whatever the
        hyperparameters say: the advantage (n-step returns, which are GAE with lambda 1 and raw
        advantages; or GAE with advantages standardised by their running scale, Sec. III-B) and the update.
        """
        if self.advantage == "nstep":
            return {"advantage": "nstep", "gae_lambda": 1.0, "normalize_advantage": False, "update": self.update}
        return {"advantage": "gae", "normalize_advantage": "running", "update": self.update}

    def apply(self, policy: str, kwargs: dict[str, Any]) -> tuple[str, dict[str, Any]]:
        """
        Apply the preset to a policy name and hyperparameters (e.g. a block of the YAML file).

        The preset's variant wins over the hyperparameters: the noise type and initialisation, the
        advantage (:meth:`algorithm_kwargs`) and the update mechanism; a preset without noise drops every
        noise setting. The rest is the hyperparameters' (the env's tuning: network, learning rate,
        ``n_steps``, the choice of noisy layers ...), with :meth:`paper_defaults` where they are silent.

        :param policy: Policy name from the hyperparameters (its kind, Mlp/Cnn/MultiInput, is kept)
        :param kwargs: Constructor keyword arguments
        :return: The preset's policy name and the new keyword arguments
        """
        kind = next((k for k in ("MultiInput", "Cnn") if k in policy), "Mlp")
        kwargs = dict(kwargs)
        policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
        if self.noisy:
            policy_kwargs.update(self.policy_kwargs)
        else:
            policy_kwargs = {k: v for k, v in policy_kwargs.items() if k not in NOISY_POLICY_KEYS}
        kwargs["policy_kwargs"] = policy_kwargs
        kwargs.update(self.algorithm_kwargs())
        for key, value in self.paper_defaults().items():
            kwargs.setdefault(key, value)  # the hyperparameters (a YAML block) may set them otherwise
        return self.policy_name(kind), kwargs

    def paper_defaults(self) -> dict[str, Any]:
        """
        The paper's settings where they differ from the constructor's defaults, used unless the
        hyperparameters set them (they tune the variant, they do not define it): the entropy weight of
        A3C (0.01, Eq. 14) and, with GAE, lambda 0.95 (Sec. III-B).
        """
        if self.advantage == "nstep":
            return {"ent_coef": 0.01}
        return {"ent_coef": 0.01, "gae_lambda": 0.95}


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("a3c", "standard A3C: asynchronous updates, no noise, n-step returns (Table III)", False, "nstep", "async"),
        Preset("a3c-gae", "A3C after new dominance function processing: GAE only, no noise", False, "gae", "async"),
        Preset(
            "noisynet-indep",
            "Deepmind's in-depended Gaussian noise processing A3C",
            True,
            "nstep",
            "async",
            {"noise_type": "independent", "noise_init": "deepmind"},
        ),
        Preset(
            "noisynet-fact",
            "A3C after decomposed Gaussian noise processing (DeepMind's factorized noise)",
            True,
            "nstep",
            "async",
            {"noise_type": "factorized", "noise_init": "deepmind"},
        ),
        Preset(
            "improved-indep",
            "improved A3C combining novel in-depended Gaussian noise and a new dominance function",
            True,
            "gae",
            "averaged",
            {"noise_type": "independent", "noise_init": "kaiming"},
        ),
        Preset(
            "improved-fact",
            "A3C after newly decomposed Gaussian noise processing, with the new advantage function",
            True,
            "gae",
            "averaged",
            {"noise_type": "factorized", "noise_init": "kaiming"},
        ),
    )
}


def get_preset(name: str) -> Preset:
    """
    Look a preset up by name.

    :param name: One of :data:`PRESETS`
    """
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"Unknown preset {name!r}; accepted names: {', '.join(PRESETS)}") from None
