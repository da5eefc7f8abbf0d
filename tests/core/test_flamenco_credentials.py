"""The Flamenco client never prints credentials of the Manager URL, sends them only as an
``Authorization`` header to that host, and refuses URLs with a query (issue 16)."""

from __future__ import annotations

import base64
import json
import socket
import threading
from http.server import BaseHTTPRequestHandler, HTTPServer

import pytest

from ldp_core.farm.errors import FarmError
from ldp_core.farm.flamenco_api import ManagerClient, redact_url


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class _Manager(BaseHTTPRequestHandler):
    seen: list = []
    redirect_to: str | None = None

    def do_GET(self):
        _Manager.seen.append(self.headers.get("Authorization"))
        if self.redirect_to:
            self.send_response(302)
            self.send_header("Location", self.redirect_to)
            self.end_headers()
            return
        body = json.dumps({"name": "Flamenco", "version": "3.7"}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


@pytest.fixture
def manager():
    server = HTTPServer(("127.0.0.1", 0), _Manager)
    _Manager.seen, _Manager.redirect_to = [], None
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()


def test_unreachable_manager_message_has_no_credentials():
    port = free_port()
    client = ManagerClient(f"http://ldp:s3cret-pw@127.0.0.1:{port}", timeout_s=5)
    with pytest.raises(FarmError) as err:
        client.version()
    text = str(err.value)
    assert f"http://127.0.0.1:{port}" in text and "s3cret" not in text and "ldp:" not in text
    assert client.url == f"http://127.0.0.1:{port}"


def test_credentials_go_as_basic_auth_to_the_manager(manager):
    client = ManagerClient(f"http://ldp:s3cret%40pw@127.0.0.1:{manager}")
    assert client.version()["name"] == "Flamenco"
    assert _Manager.seen == ["Basic " + base64.b64encode(b"ldp:s3cret@pw").decode()]
    ManagerClient(f"http://127.0.0.1:{manager}").version()
    assert _Manager.seen[-1] is None


def test_redirects_are_refused_and_not_followed_with_credentials(manager):
    _Manager.redirect_to = "http://elsewhere.invalid:9/api/v3/version?token=zzz"
    client = ManagerClient(f"http://ldp:s3cret@127.0.0.1:{manager}", busy_retries=0)
    with pytest.raises(FarmError) as err:
        client.version()
    text = str(err.value)
    assert "redirect" in text and "s3cret" not in text and "zzz" not in text
    assert len(_Manager.seen) == 1


@pytest.mark.parametrize(
    "url", ["http://m:8080/?token=abc123", "http://m:8080/#abc123", "ftp://u:abc123@m/",
            "http://u:abc123@m:notaport/"],
)  # fmt: skip
def test_bad_urls_are_refused_without_echoing_secrets(url):
    with pytest.raises(FarmError) as err:
        ManagerClient(url)
    assert "abc123" not in str(err.value)


def test_redact_url():
    assert redact_url("https://a:b@host:1/x?token=t") == "https://***@host:1/x?***"
    assert redact_url("http://host:8080") == "http://host:8080"
