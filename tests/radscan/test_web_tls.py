"""``radscan serve``'s transport rules: off the loopback address the token needs TLS (or an
explicit --insecure-http), and a served certificate really is HTTPS."""

from __future__ import annotations

import json
import shutil
import ssl
import subprocess
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("fastapi", reason="the web extra is not installed")
from radscan.cli import main  # noqa: E402
from radscan.web.auth import tls_files  # noqa: E402
from radscan.web.errors import WebConfigError  # noqa: E402
from radscan.web.server import build_app  # noqa: E402
from tests.radscan.serving import served  # noqa: E402

TOKEN = "tls-test-token-0123456"


@pytest.fixture
def pem(tmp_path: Path) -> tuple[Path, Path]:
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: no self-signed certificate to test with")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2",
                    "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1",
                    "-keyout", str(key), "-out", str(cert)], check=True, capture_output=True)
    return cert, key


def test_loopback_may_serve_plain_http() -> None:
    assert tls_files("127.0.0.1", None, None, insecure_http=False) is None
    assert tls_files("::1", None, None, insecure_http=False) is None


def test_another_host_needs_tls_or_an_explicit_insecure_http(pem: tuple[Path, Path]) -> None:
    with pytest.raises(WebConfigError, match="must not cross the network in clear text"):
        tls_files("0.0.0.0", None, None, insecure_http=False)
    assert tls_files("0.0.0.0", None, None, insecure_http=True) is None
    assert tls_files("0.0.0.0", *pem, insecure_http=False) == pem


def test_certificate_and_key_come_together_and_exist(tmp_path: Path,
                                                     pem: tuple[Path, Path]) -> None:
    with pytest.raises(WebConfigError, match="go together"):
        tls_files("127.0.0.1", pem[0], None, insecure_http=False)
    with pytest.raises(WebConfigError, match="is not a file"):
        tls_files("127.0.0.1", tmp_path / "none.pem", pem[1], insecure_http=False)


def test_serve_refuses_plain_http_off_loopback_with_exit_2(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("RADSCAN_TOKEN", TOKEN)
    assert main(["serve", "--sim", "--host", "0.0.0.0"]) == 2
    assert "clear text" in capsys.readouterr().err
    assert main(["serve", "--sim", "--robot", "robot.toml"]) == 2
    assert "not both" in capsys.readouterr().err


@pytest.fixture
def https_server(tmp_path: Path, pem: tuple[Path, Path]) -> Iterator[str]:
    app = build_app(TOKEN, db=tmp_path / "s.sqlite", out=tmp_path / "runs", seed=0)
    with served(app, ssl_certfile=str(pem[0]), ssl_keyfile=str(pem[1])) as port:
        yield f"127.0.0.1:{port}"


def test_the_served_certificate_carries_the_api(https_server: str,
                                                pem: tuple[Path, Path]) -> None:
    context = ssl.create_default_context(cafile=str(pem[0]))
    request = urllib.request.Request(f"https://{https_server}/api/state",
                                     headers={"Authorization": f"Bearer {TOKEN}"})
    with urllib.request.urlopen(request, context=context, timeout=30) as reply:
        state = json.loads(reply.read())
    assert "pose" in state
    with pytest.raises((urllib.error.URLError, ConnectionError)):  # no answer to plain HTTP
        urllib.request.urlopen(f"http://{https_server}/api/state", timeout=30)
