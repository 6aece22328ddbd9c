"""Algorithm names (command line and specs) -> learner class and default config (BenchMARL's
registry pattern): the paper's ten methods and the reference policies ``random``, ``zero`` and
``scripted``. Adding a method is one entry here, or, without editing the package, one entry
point of the group ``ugvbench.algorithms`` in the package that holds it (:func:`load_plugins`;
docs/algorithms.md, "Adding a method")."""

from __future__ import annotations

import re
from dataclasses import dataclass, is_dataclass
from importlib.metadata import entry_points
from typing import Any

from ugvbench.algos.base import EnvSpec, Learner
from ugvbench.algos.ga_maddpg import GAMADDPG, GAMADDPGConfig
from ugvbench.algos.mad3pg import MAD3PG, MAD3PGConfig
from ugvbench.algos.maddpg import MADDPG, MADDPGConfig
from ugvbench.algos.mappo import MAPPO, MAPPOConfig
from ugvbench.algos.masac import MASAC, MASACConfig
from ugvbench.algos.matd3 import MATD3, MATD3Config
from ugvbench.algos.mqmix import MQMIX, MQMIXConfig
from ugvbench.algos.probe_policies import (
    BSAway,
    BSAwayConfig,
    CommSeeker,
    CommSeekerConfig,
    NavigatorBS,
    NavigatorBSConfig,
)
from ugvbench.algos.r_maddpg import RMADDPG, RMADDPGConfig
from ugvbench.algos.random_policy import RandomPolicy, RandomPolicyConfig
from ugvbench.algos.rmappo import RMAPPO, RMAPPOConfig
from ugvbench.algos.rmatd3 import RMATD3, RMATD3Config
from ugvbench.algos.scripted_policy import (
    ScriptedNavigator,
    ScriptedNavigatorConfig,
    ZeroPolicy,
    ZeroPolicyConfig,
)
from ugvbench.fields import build_config, fields_markdown, legend_markdown

__all__ = [
    "ALGORITHMS",
    "PLUGIN_GROUP",
    "AlgorithmEntry",
    "PluginError",
    "UnknownAlgorithmError",
    "configs_markdown",
    "get",
    "load_plugins",
    "make_config",
    "make_learner",
]

#: The entry-point group of methods kept outside the package: each entry point names an
#: :class:`AlgorithmEntry` (``[project.entry-points."ugvbench.algorithms"]`` in its
#: ``pyproject.toml``: ``my-method = "my_package.my_method:ENTRY"``).
PLUGIN_GROUP = "ugvbench.algorithms"
_NAME = re.compile(r"^[a-z0-9][a-z0-9-]{0,39}$")


class UnknownAlgorithmError(ValueError):
    """An algorithm name that the project does not know."""


class PluginError(ValueError):
    """A method of the ``ugvbench.algorithms`` entry points that cannot be registered."""


@dataclass(frozen=True)
class AlgorithmEntry:
    """One method: its name, reference, learner class and config dataclass."""

    name: str
    reference: str
    learner: type[Learner]
    config: type


ALGORITHMS: dict[str, AlgorithmEntry] = {
    e.name: e
    for e in [
        AlgorithmEntry(
            "ga-maddpg", "the paper: MADDPG + genetic hyperparameters", GAMADDPG, GAMADDPGConfig
        ),
        AlgorithmEntry("maddpg", "Lowe et al. 2017; openai/maddpg", MADDPG, MADDPGConfig),
        AlgorithmEntry(
            "r-maddpg", "Wang, Everett, How 2020; marlbenchmark/off-policy", RMADDPG, RMADDPGConfig
        ),
        AlgorithmEntry("mappo", "Yu et al. 2022; marlbenchmark/on-policy", MAPPO, MAPPOConfig),
        AlgorithmEntry("rmappo", "Yu et al. 2022; marlbenchmark/on-policy", RMAPPO, RMAPPOConfig),
        AlgorithmEntry(
            "mqmix", "QMIX (Rashid et al. 2018) with a mellowmax target", MQMIX, MQMIXConfig
        ),
        AlgorithmEntry("masac", "SAC (Haarnoja et al. 2018), CTDE", MASAC, MASACConfig),
        AlgorithmEntry("mad3pg", "D4PG (Barth-Maron et al. 2018)", MAD3PG, MAD3PGConfig),
        AlgorithmEntry("matd3", "Ackermann et al. 2019", MATD3, MATD3Config),
        AlgorithmEntry("rmatd3", "R-MADDPG with MATD3's critics", RMATD3, RMATD3Config),
        # not among the paper's ten: reference policies, which need no training
        AlgorithmEntry("random", "uniform random actions", RandomPolicy, RandomPolicyConfig),
        AlgorithmEntry(
            "zero", "the zero action: every vehicle stands still", ZeroPolicy, ZeroPolicyConfig
        ),
        AlgorithmEntry(
            "scripted",
            "CommNav only: UGVs assigned to targets, PD steering; the BS follows the centroid",
            ScriptedNavigator,
            ScriptedNavigatorConfig,
        ),
        # reference policies that probe the reward (issue 30, SPEC 5)
        AlgorithmEntry(
            "navigator-bs",
            "CommNav only: the scripted navigator, the BS steered to serve the UGVs",
            NavigatorBS,
            NavigatorBSConfig,
        ),
        AlgorithmEntry(
            "comm-seeker",
            "CommNav only: UGVs park at good-SIR spots, the BS inside the area; no target",
            CommSeeker,
            CommSeekerConfig,
        ),
        AlgorithmEntry(
            "bs-away",
            "CommNav only: the comm seeker with the BS at the area's edge or beyond",
            BSAway,
            BSAwayConfig,
        ),
    ]
}


#: The methods of the package itself (a plugin may not replace one).
BUILT_IN = frozenset(ALGORITHMS)


def load_plugins() -> list[str]:
    """Register the methods of the installed packages' ``ugvbench.algorithms`` entry points
    (:data:`PLUGIN_GROUP`); the names registered now. Run when this module is imported, so a
    sweep's workers, which import it, know the same methods. A plugin that does not load, or
    whose entry is not a new method of a valid name with a :class:`Learner` and a dataclass
    config, is a :class:`PluginError` naming its entry point."""
    added = []
    for ep in sorted(entry_points(group=PLUGIN_GROUP), key=lambda e: e.name):
        where = f"entry point {ep.name!r} ({ep.value}) of group {PLUGIN_GROUP}"
        try:
            entry = ep.load()
        except Exception as err:  # any import error of the plugin's code
            raise PluginError(f"{where}: cannot be loaded ({type(err).__name__}: {err})") from None
        why = _plugin_problem(entry, ep.name)
        if why:
            raise PluginError(f"{where}: {why}; fix or uninstall the package that declares it")
        if ep.name in ALGORITHMS:
            if ALGORITHMS[ep.name] is entry:
                continue  # loaded before
            raise PluginError(f"{where}: the name {ep.name!r} is taken by another method")
        ALGORITHMS[ep.name] = entry
        added.append(ep.name)
    return added


def _plugin_problem(entry: object, name: str) -> str:
    if not isinstance(entry, AlgorithmEntry):
        what = f"the class {entry.__name__}" if isinstance(entry, type) else type(entry).__name__
        return f"names {what}, not an AlgorithmEntry (ugvbench.algos.registry)"
    if entry.name != name or not _NAME.match(name):
        return f"its entry is named {entry.name!r}; name both alike, a slug of [a-z0-9-]"
    if name in BUILT_IN:
        return f"{name!r} is a method of ugvbench itself"
    if not (isinstance(entry.learner, type) and issubclass(entry.learner, Learner)):
        return "its learner is not a subclass of ugvbench.algos.base.Learner"
    if getattr(entry.learner, "name", None) != name:
        return f"its learner's name is {getattr(entry.learner, 'name', None)!r}, not {name!r}"
    if not (isinstance(entry.config, type) and is_dataclass(entry.config)):
        return "its config is not a dataclass"
    return ""


def get(name: str) -> AlgorithmEntry:
    """The entry of ``name``; an unknown name raises with the allowed names."""
    if name not in ALGORITHMS:
        raise UnknownAlgorithmError(
            f"algorithm: unknown algorithm {name!r}; choose one of {sorted(ALGORITHMS)}"
        )
    return ALGORITHMS[name]


def make_config(name: str, **overrides: Any) -> Any:
    """The default config of ``name`` with ``overrides``, validated
    (:func:`ugvbench.fields.build_config`: declared types without coercion, finite numbers,
    each field's bounds, then the config's checks across fields); every error is a
    :class:`~ugvbench.fields.FieldError` naming the field."""
    return build_config(get(name).config, overrides, f"{name} config")


def make_learner(name: str, spec: EnvSpec, seed: int, **overrides: Any) -> Learner:
    """A learner of method ``name`` for ``spec``."""
    return get(name).learner(spec, make_config(name, **overrides), seed)


def configs_markdown() -> str:
    """The defaults of every built-in method's config, one table each (field, default, bounds,
    source, meaning): the generated part of docs/algorithms.md, "Every method's defaults"."""
    parts = [legend_markdown()]
    for name in (n for n in ALGORITHMS if n in BUILT_IN):
        entry = ALGORITHMS[name]
        head = f"### `{name}`: `{entry.config.__name__}` ({entry.reference})"
        table = fields_markdown(entry.config)
        if table.count("\n") < 2:
            table = "No settings."
        parts.append(f"{head}\n\n{table}")
    return "\n\n".join(parts)


load_plugins()
