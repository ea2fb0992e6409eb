"""``method=``: every algorithm is a method at its own defaults (no config file), and each file in
conf/method/ changes at least one setting (none only restates defaults)."""
from importlib import resources

import pytest
from omegaconf import OmegaConf

from torchrl_damac.algorithms import ALGORITHMS
from torchrl_damac.train.app import to_run_config

from test_app import compose_cfg


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_method_of_an_algorithm_is_the_algorithm_at_its_defaults(name):
    by_method = to_run_config(compose_cfg([f"method={name}", "experiment=paper"]))
    by_algo = to_run_config(compose_cfg([f"algo={name}", "experiment=paper"]))
    assert by_method == by_algo and by_method.algo.name == name


def test_every_method_file_changes_a_setting():
    files = sorted(p for p in resources.files("torchrl_damac.conf").joinpath("method").iterdir()
                   if p.name.endswith(".yaml"))
    assert [p.name for p in files] == ["damac_ent.yaml", "damac_quick.yaml"]
    for path in files:
        method = path.name[:-5]
        algo = OmegaConf.load(path)["defaults"][0]["override /algo"]
        settings = lambda overrides: OmegaConf.to_container(  # noqa: E731
            OmegaConf.structured(to_run_config(compose_cfg(overrides))))
        with_method, plain = settings([f"method={method}"]), settings([f"algo={algo}"])
        assert with_method != plain, f"{path.name} only restates the defaults of algo={algo}"
