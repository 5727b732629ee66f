"""The search spaces of a study (``--search``): each space's parameters and ranges, sampling a
trial's parameters and splitting them back into hyperparameters (``--params``) and
``MUNConfig`` fields (``--mun``)."""

from __future__ import annotations

from typing import Any, Dict, Tuple


#: search spaces: name -> parameter -> (kind, arguments); kinds ``log`` / ``float`` / ``int``
#: (low, high) and ``cat`` (choices). ``dqn`` and ``teacher`` keys are the method's
#: hyperparameters (``--params``), the others MUNConfig fields (``--mun``)
SEARCH_SPACES: Dict[str, Dict[str, Tuple[str, Any]]] = {
    "dqn": {
        "learning_rate": ("log", (3e-5, 1e-3)),  # initial rate of the linear decay (lin_<value>)
        "batch_size": ("cat", (64, 128, 256)),
        "gamma": ("cat", (0.9, 0.95, 0.98, 0.99)),
        "tau": ("cat", (0.01, 0.05, 0.1, 0.5, 1.0)),
        "exploration_fraction": ("float", (0.05, 0.3)),
        "exploration_final_eps": ("float", (0.01, 0.2)),
        "n_steps": ("cat", (1, 2, 3, 5)),
        "train_freq": ("cat", (1, 2, 4)),
    },
    "teacher": {
        "learning_rate": ("log", (2e-4, 3e-3)),  # Adam's initial rate of the wall-time decay
        "final_lr_fraction": ("log", (0.01, 0.3)),
        "batch_size": ("cat", (128, 256, 512)),
        "gradient_steps": ("cat", (200, 400, 600, 1000)),
        "uds_per_round": ("cat", (100, 200, 400, 800)),
        "epsilon_rollin": ("float", (0.1, 0.5)),
        "epsilon_rollout": ("float", (0.0, 0.3)),
    },
    "reward": {
        "alpha1": ("float", (0.0, 2.0)),
        "alpha2": ("float", (0.0, 2.0)),
        "alpha3": ("float", (0.0, 2.0)),
        "d_p": ("float", (0.0, 6.0)),
    },
    "heatmap": {
        "coh_r_m": ("float", (25.0, 300.0)),
        "broad_r": ("int", (1, 10)),
        "heatmap_iters": ("int", (1, 6)),
    },
}
#: ``--search`` choices
SEARCHES = ("dqn", "teacher", "reward", "heatmap", "all")
#: the spaces each training method can search (``all``: every one of them)
METHOD_SEARCHES = {"dqn": ("dqn", "reward", "heatmap"), "teacher": ("teacher", "heatmap")}
#: what a trial's value is, by the score its runs are judged by
VALUE_TEXT = {"served_final": "best evaluation's mean final served users on the validation pool",
              "frac_best_known": "best validation's served users over the best known on the stream's validation UDs"}


def search_keys(search: str, method: str = "dqn") -> Dict[str, Tuple[str, Any]]:
    """The parameters of a ``--search`` choice.

    :param search: ``dqn``, ``teacher``, ``reward``, ``heatmap`` or ``all`` (the method's spaces)
    :param method: the training method, ``dqn`` or ``teacher`` (:data:`METHOD_SEARCHES`)
    """
    if search not in SEARCHES:
        raise ValueError(f"--search={search!r}: expected one of {SEARCHES}")
    if method not in METHOD_SEARCHES:
        raise ValueError(f"method={method!r}: expected one of {tuple(METHOD_SEARCHES)}")
    if search not in ("all",) + METHOD_SEARCHES[method]:
        raise ValueError(f"--search={search!r}: not a space of --method {method} "
                         f"(its spaces: {', '.join(METHOD_SEARCHES[method])}, all)")
    names = list(METHOD_SEARCHES[method]) if search == "all" else [search]
    return {k: v for n in names for k, v in SEARCH_SPACES[n].items()}


def sample_params(trial: Any, search: str, method: str = "dqn") -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Sample one trial's parameters.

    :param trial: an ``optuna.Trial``
    :param search: the search space (:data:`SEARCHES`)
    :param method: the training method
    :return: ``(hyperparameter overrides, MUNConfig overrides)``
    """
    params: Dict[str, Any] = {}
    for name, (kind, args) in search_keys(search, method).items():
        if kind == "log":
            params[name] = trial.suggest_float(name, *args, log=True)
        elif kind == "float":
            params[name] = trial.suggest_float(name, *args)
        elif kind == "int":
            params[name] = trial.suggest_int(name, *args)
        else:
            params[name] = trial.suggest_categorical(name, list(args))
    return split_params(params, method)


def split_params(params: Dict[str, Any], method: str = "dqn") -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """A trial's ``params`` -> ``(hyperparameters, MUNConfig fields)`` as the run used them (a
    DQN's learning rate as ``lin_<value>``, the decay of ``dqn.yml``).

    :param params: the trial's parameters
    :param method: the training method (whose space holds the hyperparameters)
    """
    space = SEARCH_SPACES[method]
    hp = {k: v for k, v in params.items() if k in space}
    mun = {k: v for k, v in params.items() if k not in space}
    if method == "dqn" and "learning_rate" in hp:
        hp["learning_rate"] = f"lin_{hp['learning_rate']:.6g}"
    return hp, mun
