"""Hydra's composition of a sweep's job configs, made cheaper without changing what it
gives: each function patches one step of Hydra (1.3) that a sweep repeated for every job,
so that it is done once, and every job still gets, and records, the config Hydra would
compose for it (tests/test_pipeline.py compares each job's records with Hydra's compose).
:func:`install` applies them all; each is applied once, however often it is called.
"""

from __future__ import annotations

import copy
import functools
import sys

import yaml
from omegaconf import OmegaConf


def install() -> None:
    """Every patch of this module."""
    parse_each_config_file_once()
    no_composition_for_the_mode()
    merge_each_defaults_list_once()
    build_each_defaults_list_once()


def merge_each_defaults_list_once() -> None:
    """Hydra merges the config files of a job's defaults list afresh for every job
    (~60 ms of OmegaConf merges), though the jobs of a sweep that differ only in values
    (M=1,3,5,10) have the same list: 4 lists for the 16 jobs of the main sweep. Each
    list's merge is kept, before any value override is applied, and every job gets a
    deep copy of it (~13 ms), on which Hydra goes on as before (its value overrides, its
    records). The key is everything the merge reads: each entry's file, package and
    whether it is primary, and the repository's sources. Patched once, however often
    a process installs it."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    merge = ConfigLoaderImpl._compose_config_from_defaults_list
    merge = getattr(merge, "__wrapped__", merge)
    merged: dict = {}

    @functools.wraps(merge)
    def merged_once(self, defaults, repo):
        key = (
            tuple((d.config_path, d.package, d.primary, d.is_self, d.parent) for d in defaults),
            tuple((source.path, source.scheme()) for source in repo.get_sources()),
        )
        if key not in merged:
            merged[key] = merge(self, defaults, repo)
        return copy.deepcopy(merged[key])

    ConfigLoaderImpl._compose_config_from_defaults_list = merged_once


def build_each_defaults_list_once() -> None:
    """Hydra builds a job's defaults list (the tree of config groups chosen, ~60 ms)
    afresh for every job, though it depends only on the job's config-group overrides
    (algo=fat, +experiment=...), not on its values (M=3). Each list is kept per set of
    group overrides; a job sharing them gets the kept list and tree with its own value
    overrides (Hydra's Overrides of the job's overrides, which sorts them into groups
    and values as before) and the kept list's choices. Patched once, however often
    a process installs it."""
    from hydra._internal import config_loader_impl
    from hydra._internal.defaults_list import DefaultsList, Overrides

    build = getattr(
        config_loader_impl.create_defaults_list,
        "__wrapped__",
        config_loader_impl.create_defaults_list,
    )
    built: dict = {}

    @functools.wraps(build)
    def built_once(repo, config_name, overrides_list, prepend_hydra, skip_missing):
        overrides = Overrides(repo=repo, overrides_list=overrides_list)
        values = {id(o) for o in overrides.config_overrides}
        key = (
            config_name,
            prepend_hydra,
            skip_missing,
            tuple(o.input_line for o in overrides_list if id(o) not in values),
            tuple((source.path, source.scheme()) for source in repo.get_sources()),
        )
        if key not in built:
            built[key] = build(repo, config_name, overrides_list, prepend_hydra, skip_missing)
        kept = built[key]
        overrides.known_choices = dict(kept.overrides.known_choices)
        overrides.known_choices_per_group = dict(kept.overrides.known_choices_per_group)
        return DefaultsList(
            defaults=kept.defaults,
            config_overrides=overrides.config_overrides,
            defaults_tree=kept.defaults_tree,
            overrides=overrides,
        )

    config_loader_impl.create_defaults_list = built_once


MULTIRUN_FLAGS = ("-m", "--multirun")


def no_composition_for_the_mode() -> None:
    """Hydra composes the whole primary config once (0.16-0.20 s) only to read
    ``hydra.mode`` from it, before composing it again for the run. With -m on the command
    line the run is a multirun whatever the config says, and no file of conf/ sets the
    mode, so the answer is left to Hydra's default (None: it adds hydra.mode=MULTIRUN to
    the overrides, as it does for a config without a mode). Without -m Hydra asks as
    before: a preset may set the mode."""
    from hydra._internal.hydra import Hydra

    get_mode = getattr(Hydra.get_mode, "__wrapped__", Hydra.get_mode)

    @functools.wraps(get_mode)
    def mode_of_the_command_line(self, config_name, overrides):
        if any(arg in MULTIRUN_FLAGS for arg in sys.argv[1:]):
            return None
        return get_mode(self, config_name, overrides)

    Hydra.get_mode = mode_of_the_command_line


def parse_each_config_file_once() -> None:
    """Hydra reads and parses every YAML file of the config tree again for every job:
    about 280 parses in a 16-job sweep, a fifth of a warm sweep's time. Each file's
    text is parsed once: ``OmegaConf.load`` of an open file keeps what YAML gave for
    that text and builds each config from a copy of it (the same config, as the text
    is the same). Patched once, however often a process installs it."""
    from omegaconf._utils import get_yaml_loader

    load, parsed = getattr(OmegaConf.load, "__wrapped__", OmegaConf.load), {}

    @functools.wraps(load)
    def load_once(file_):
        if not hasattr(file_, "read"):
            return load(file_)
        text = file_.read()
        if text not in parsed:
            parsed[text] = yaml.load(text, Loader=get_yaml_loader())
        obj = parsed[text]
        if obj is not None and not isinstance(obj, (list, dict, str)):
            raise OSError(f"Invalid loaded object type: {type(obj).__name__}")
        return OmegaConf.create() if obj is None else OmegaConf.create(copy.deepcopy(obj))

    OmegaConf.load = staticmethod(load_once)
