"""When bubblewrap cannot start a sandbox, /readyz's sandbox check says why (bwrap's own words,
and in a container the flag that lets it mount /proc); where only the hostname is refused
(podman's seccomp profile), the sandbox runs without its own hostname."""

from __future__ import annotations

import os
import stat

import pytest

from app.sandbox import isolation, isolation_status


def _install(tmp_path, monkeypatch, body: str):
    script = tmp_path / "bwrap"
    script.write_text("#!/bin/sh\n" + body)
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    isolation.bubblewrap_probe.cache_clear()
    return script


@pytest.fixture
def fake_bwrap(tmp_path, monkeypatch):
    """A `bwrap` on PATH that fails the way it does in a container with a masked /proc."""
    yield _install(tmp_path, monkeypatch, "echo \"bwrap: Can't mount proc on /newroot/proc: "
                   "Operation not permitted\" >&2\nexit 1\n")
    isolation.bubblewrap_probe.cache_clear()


def test_a_refused_hostname_costs_only_the_hostname(tmp_path, monkeypatch):
    _install(tmp_path, monkeypatch, 'for a in "$@"; do [ "$a" = --hostname ] && '
             "{ echo \"bwrap: Can't set hostname to sandbox: Operation not permitted\" >&2; exit 1; }; "
             "done\nexit 0\n")
    try:
        probe = isolation.bubblewrap_probe()
        assert probe.path == str(tmp_path / "bwrap") and probe.set_hostname is False
        plan = isolation.plan("auto")
        assert plan.mode == "bubblewrap"
        assert "--hostname" not in plan.argv and "--unshare-uts" in plan.argv
    finally:
        isolation.bubblewrap_probe.cache_clear()


def test_a_refused_proc_mount_is_reported_with_the_container_flag(fake_bwrap):
    path, why, _ = isolation.bubblewrap_probe()
    assert path is None
    assert "Can't mount proc" in why and "systempaths=unconfined" in why
    status = isolation_status()
    assert status["bubblewrap"] is False and status["level"] in ("seccomp", "rlimits")
    assert status["bubblewrap_unavailable"] == why


def test_required_bubblewrap_names_the_reason(fake_bwrap):
    with pytest.raises(RuntimeError, match="Can't mount proc"):
        isolation.plan("bubblewrap")


def test_no_bwrap_at_all(tmp_path, monkeypatch):
    monkeypatch.setattr(isolation.shutil, "which", lambda name: None)
    isolation.bubblewrap_probe.cache_clear()
    try:
        assert isolation.bubblewrap_probe().why_not == "bwrap is not installed (apt-get install bubblewrap)"
        assert isolation.plan("auto").mode == "process"
    finally:
        isolation.bubblewrap_probe.cache_clear()
