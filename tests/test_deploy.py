"""The deployment files run what the cluster bed runs: the same commands, flags and
environment (``deploy/compose.yaml``, ``deploy/kubernetes/``, ``tests/cluster/bed.py``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from .cluster.bed import Bed
from .helpers import ROOT

DEPLOY = ROOT / "deploy"
#: What a container knows of itself and the bed must say: its address and its name.
OWN = {"--host", "--name"}
#: What the bed sets only because it runs from a checkout, not from the image.
CHECKOUT = {"PYTHONPATH", "HOME"}


def _flags(command: list[str]) -> set[str]:
    return {part for part in command if part.startswith("--")}


def _role(command: list[str]) -> str:
    words = [Path(part).name for part in command[:4]]
    return next(w for w in ("serve", "worker", "scheduler") if w in words)


def _compose() -> list[tuple[list[str], set[str]]]:
    services = yaml.safe_load((DEPLOY / "compose.yaml").read_text())["services"]
    found = []
    for name, service in services.items():
        command = service.get("command", [])
        if name not in ("db", "store", "bucket"):
            found.append((command, set(service.get("environment", {}))))
    return found


def _kubernetes() -> list[tuple[list[str], set[str]]]:
    found = []
    for path in sorted((DEPLOY / "kubernetes").glob("*.yaml")):
        for document in yaml.safe_load_all(path.read_text()):
            spec: dict[str, Any] = document.get("spec", {}).get("template", {}).get("spec", {})
            for container in spec.get("containers", []):
                if container["name"] in ("api", "worker", "scheduler"):
                    env = {item["name"] for item in container.get("env", [])}
                    found.append((container["command"], env))
    return found


@pytest.fixture(scope="module")
def bed() -> Bed:
    return Bed(Path("/nonexistent-bed"))  # its commands only: nothing is made


@pytest.mark.parametrize("deployment", [_compose, _kubernetes], ids=["compose", "kubernetes"])
def test_deployments_run_the_beds_commands(deployment: Any, bed: Bed) -> None:
    ours = {
        "serve": (bed.serve_command("api-1"), {*bed.s3_env}),
        "worker": (bed.worker_command("worker-1"), {*bed.s3_env}),
        "scheduler": (bed.scheduler_command(), set()),
    }
    seen = set()
    for command, env in deployment():
        role = _role(command)
        seen.add(role)
        expected, expected_env = ours[role]
        assert _flags(command) == _flags(expected) - (OWN if role != "serve" else set()), role
        assert expected_env - CHECKOUT <= env, role
        if role == "serve":  # the values that must agree between nodes
            for flag in ("--store", "--auth", "--port"):
                assert command[command.index(flag) + 1] == expected[expected.index(flag) + 1]
        if role == "worker":
            assert (
                "service.jobs.worker_setup" in command
                and command[command.index("--nthreads") + 1] == "1"
            )
    assert seen == {"serve", "worker", "scheduler"}


def test_compose_has_the_beds_hosts() -> None:
    services = set(yaml.safe_load((DEPLOY / "compose.yaml").read_text())["services"])
    assert {"db", "store", "scheduler", "api-1", "api-2", "worker-1", "worker-2"} <= services
