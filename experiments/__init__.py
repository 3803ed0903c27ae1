"""experiments: rerun the paper's Figure 3 and go beyond it, from TOML configs.

``python -m experiments run CONFIG`` runs a campaign of real maze trials
(stl_cbf.maze.trial.run_trial) in the rps shim, in parallel, resumably and bit-reproducibly;
``plot``, ``table``, ``animate`` and ``still`` read the saved records (never re-simulating). See
experiments/__main__.py for the commands and experiments/runner.py for the campaign directory
format. Not uploaded to the Robotarium (Python 3.11: tomllib).
"""

from experiments.config import ConfigError, ExperimentConfig, load_config
from experiments.runner import Campaign, CampaignError, RunReport, run_campaign, trial_seeds
from experiments.stats import clopper_pearson_upper

__all__ = [
    "Campaign",
    "CampaignError",
    "ConfigError",
    "ExperimentConfig",
    "RunReport",
    "clopper_pearson_upper",
    "load_config",
    "run_campaign",
    "trial_seeds",
]
