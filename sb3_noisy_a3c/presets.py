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
    :param normalize_advantage: How GAE's advantages are scaled (``normalize_advantage`` of
        :class:`~sb3_noisy_a3c.NoisyA3C`); None: the paper's standardisation by their running scale
    :param tuned_scale: Whether the advantage scale is the hyperparameters' (a YAML block's
        ``normalize_advantage``, tuned with the rest of the block) and ``normalize_advantage`` only the scale
        where they are silent; False: the preset's scale wins, as it defines the variant
    :param change: For a rung of an ablation ladder (:data:`LADDERS`): the one thing it changes from the rung below
    """

    name: str
    description: str
    noisy: bool
    advantage: str
    update: str
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    normalize_advantage: bool | str | None = None
    tuned_scale: bool = False
    change: str = ""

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
        advantages; or GAE with the preset's scale, the paper's running one by default, Sec. III-B, which a
        ``tuned_scale`` preset leaves to :meth:`paper_defaults`) and the update.
        """
        if self.advantage == "nstep":
            return {"advantage": "nstep", "gae_lambda": 1.0, "normalize_advantage": False, "update": self.update}
        if self.tuned_scale:  # the scale comes with the hyperparameters' tuning (paper_defaults: where silent)
            return {"advantage": "gae", "update": self.update}
        return {"advantage": "gae", "normalize_advantage": self._scale(), "update": self.update}

    def _scale(self) -> bool | str:
        return "running" if self.normalize_advantage is None else self.normalize_advantage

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
            # the variants were defined and measured with NoisyNet's uniform means; a block may choose otherwise
            policy_kwargs.setdefault("mu_init", "noisynet")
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
        A3C (0.01, Eq. 14) and, with GAE, lambda 0.95 (Sec. III-B); with ``tuned_scale``, also the
        preset's advantage scale.
        """
        if self.advantage == "nstep":
            return {"ent_coef": 0.01}
        defaults: dict[str, Any] = {"ent_coef": 0.01, "gae_lambda": 0.95}
        if self.tuned_scale:
            defaults["normalize_advantage"] = self._scale()
        return defaults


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


def _ladder(noise_type: str) -> tuple[Preset, ...]:
    """From standard A3C to the paper's improved A3C, one change a rung (the first three rungs have no noise)."""
    suffix = "" if noise_type == "independent" else "-fact"
    noise = {"noise_type": noise_type}
    return (
        Preset("ladder-a3c", "standard A3C (with one learner: A2C)", False, "nstep", "async", change="-"),
        Preset(
            "ladder-gae",
            "+ GAE",
            False,
            "gae",
            "async",
            normalize_advantage=False,
            change="advantage: GAE (lambda 0.95) instead of n-step returns, advantages as they are",
        ),
        Preset(
            "ladder-std",
            "+ standardised advantages",
            False,
            "gae",
            "async",
            change="advantages standardised by their running scale (Sec. III-B)",
        ),
        Preset(
            f"ladder-noise{suffix}",
            f"+ {noise_type} noise, DeepMind's initialisation",
            True,
            "gae",
            "async",
            {**noise, "noise_init": "deepmind"},
            change=f"NoisyNet heads, {noise_type} Gaussian noise, DeepMind's initialisation",
        ),
        Preset(
            f"ladder-kaiming{suffix}",
            "+ the paper's Kaiming initialisation",
            True,
            "gae",
            "async",
            {**noise, "noise_init": "kaiming"},
            change="noise initialisation: the paper's Kaiming variant (Eq. 9) instead of DeepMind's",
        ),
        Preset(
            f"ladder-averaged{suffix}",
            "+ averaged gradients: the paper's improved A3C",
            True,
            "gae",
            "averaged",
            {**noise, "noise_init": "kaiming"},
            change="update: the paper's averaged gradients instead of Hogwild (the same with one learner)",
        ),
    )


#: The one-change-a-rung ablation ladders, by noise type: standard A3C -> + GAE -> + standardisation -> + noise
#: with DeepMind's initialisation -> + the paper's Kaiming initialisation -> + averaged gradients. The top rung
#: is ``improved-indep`` (``improved-fact``), the bottom one ``a3c``, under the ladder's names.
LADDERS: dict[str, tuple[Preset, ...]] = {"independent": _ladder("independent"), "factorized": _ladder("factorized")}

#: Variants of the package's own, measured beside the paper's on the suite (``benchmarks/table3.py --budget
#: medium``, docs/benchmarks.md): ``noisy-gae-async`` is the ladder's ``ladder-kaiming`` rung with GAE's advantages
#: as they are unless the hyperparameters set their scale (the CartPole blocks were tuned with the running scale,
#: and collapsed without it). The ladder showed the running scale hurting on LunarLander-v3 and the averaged update
#: (one step per global batch where Hogwild's K learners take K) collapsing LunarLander-v3 and Freeway at 100k steps
PACKAGE_PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            "noisy-gae-async",
            "NoisyNet heads (independent, the paper's Kaiming initialisation), GAE with advantages as they are, "
            "asynchronous learners",
            True,
            "gae",
            "async",
            {"noise_type": "independent", "noise_init": "kaiming"},
            normalize_advantage=False,
            tuned_scale=True,
        ),
    )
}

#: The package's recommended preset (the CLI's default candidate); its figures on the suite: docs/benchmarks.md
RECOMMENDED_PRESET = "noisy-gae-async"

#: Every named variant: the paper's six (:data:`PRESETS`), the package's (:data:`PACKAGE_PRESETS`) and the rungs
#: of the ladders
ALL_PRESETS: dict[str, Preset] = {
    **PRESETS,
    **PACKAGE_PRESETS,
    **{p.name: p for ladder in LADDERS.values() for p in ladder},
}


def get_preset(name: str) -> Preset:
    """
    Look a preset up by name.

    :param name: One of :data:`ALL_PRESETS` (the paper's six, the package's and the ladders' rungs)
    """
    try:
        return ALL_PRESETS[name]
    except KeyError:
        raise ValueError(f"Unknown preset {name!r}; accepted names: {', '.join(ALL_PRESETS)}") from None
