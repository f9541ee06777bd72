"""One list of policy names: the registry. The wire schema's Literal (schemas import nothing of the
project) and the CLIs' choices must name the same policies, in the same order."""

import argparse
from typing import get_args

import pytest

from doremi.cli import build_parser
from orchestrator.policies import POLICIES, POLICY_NAMES, make_policy
from schemas.orchestrator import PolicyName, TaskCreate


def test_the_wire_schema_names_the_registered_policies():
    assert get_args(PolicyName) == POLICY_NAMES == tuple(POLICIES)


@pytest.mark.parametrize("command", ["run", "video"])
def test_the_cli_offers_the_registered_policies(command):
    subparsers = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    policy = next(a for a in subparsers.choices[command]._actions if a.dest == "policy")
    assert tuple(policy.choices) == POLICY_NAMES


@pytest.mark.parametrize("name", POLICY_NAMES)
def test_each_name_builds_the_policy_of_that_name(name):
    spec = TaskCreate(task="stack_in_order", instruction="Stack blocks", policy=name, replan_period_s=2.5)
    policy = make_policy(spec)
    assert policy.name == name
    if name == "periodic":
        assert policy.period_s == 2.5
