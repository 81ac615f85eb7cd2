"""The link-impairment proxy: loss, duplication, reordering and delay on loopback UDP."""

from __future__ import annotations

import itertools
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest

from tools.linkproxy import Impairment, LinkProxy, main

N = 2000


class _Pair:
    """A client socket and a server socket on loopback, the proxy between them."""

    def __init__(self, out: Impairment | None = None, back: Impairment | None = None, seed: int = 0) -> None:
        self.server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.server.bind(("127.0.0.1", 0))
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.client.bind(("127.0.0.1", 0))
        self.client.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.proxy = LinkProxy(("127.0.0.1", 0), self.server.getsockname(), out=out, back=back,
                               seed=seed).start()

    def send(self, n: int, gap_s: float = 0.0) -> None:
        """Datagrams ``0..n-1`` (4-byte big-endian counters) from the client through the proxy."""
        for i in range(n):
            self.client.sendto(i.to_bytes(4, "big"), self.proxy.listen_address)
            if gap_s:
                time.sleep(gap_s)
            elif i % 50 == 49:
                time.sleep(0.001)  # keep the proxy's socket buffer from overflowing

    def receive(self, sock: socket.socket, quiet_s: float = 0.3) -> list[tuple[int, float]]:
        """(counter, arrival time) of everything arriving until ``quiet_s`` passes without any."""
        got: list[tuple[int, float]] = []
        sock.settimeout(quiet_s)
        while True:
            try:
                data = sock.recv(100)
            except TimeoutError:
                return got
            got.append((int.from_bytes(data, "big"), time.monotonic()))

    def close(self) -> None:
        self.proxy.close()
        self.server.close()
        self.client.close()


@pytest.fixture
def pairs() -> Iterator[list[_Pair]]:
    made: list[_Pair] = []
    yield made
    for p in made:
        p.close()


def _pair(pairs: list[_Pair], **kw: object) -> _Pair:
    p = _Pair(**kw)  # type: ignore[arg-type]
    pairs.append(p)
    return p


@pytest.mark.parametrize("loss", [0.1, 0.3])
def test_loss_rate_within_tolerance(pairs: list[_Pair], loss: float) -> None:
    p = _pair(pairs, out=Impairment(loss=loss), seed=3)
    p.send(N)
    got = p.receive(p.server)
    stats = p.proxy.stats()["out"]
    assert stats["received"] == N and stats["dropped"] + stats["sent"] == N
    sigma = (N * loss * (1 - loss)) ** 0.5
    assert abs(stats["dropped"] - N * loss) < 4 * sigma
    assert len(got) == stats["sent"]  # nothing else lost on loopback
    assert [c for c, _ in got] == sorted(c for c, _ in got)  # loss alone keeps the order


def test_the_same_seed_drops_the_same_datagrams(pairs: list[_Pair]) -> None:
    runs = []
    for _ in range(2):
        p = _pair(pairs, out=Impairment(loss=0.2), seed=7)
        p.send(500)
        runs.append([c for c, _ in p.receive(p.server)])
    assert runs[0] == runs[1] and 300 < len(runs[0]) < 500


def test_duplication(pairs: list[_Pair]) -> None:
    p = _pair(pairs, out=Impairment(duplicate=0.25), seed=1)
    p.send(N)
    got = [c for c, _ in p.receive(p.server)]
    stats = p.proxy.stats()["out"]
    assert set(got) == set(range(N))
    assert len(got) == N + stats["duplicated"]
    assert abs(stats["duplicated"] - 0.25 * N) < 4 * (N * 0.25 * 0.75) ** 0.5


def test_reordering_swaps_neighbours_and_loses_nothing(pairs: list[_Pair]) -> None:
    p = _pair(pairs, out=Impairment(reorder=0.2), seed=2)
    p.send(N)
    got = [c for c, _ in p.receive(p.server)]
    assert sorted(got) == list(range(N))
    inversions = sum(b < a for a, b in itertools.pairwise(got))
    reordered = p.proxy.stats()["out"]["reordered"]
    assert 0.1 * N < reordered < 0.3 * N and inversions == reordered


def test_delay_and_jitter(pairs: list[_Pair]) -> None:
    p = _pair(pairs, out=Impairment(delay_s=0.05, jitter_s=0.02), seed=4)
    sent = []
    got: list[tuple[int, float]] = []
    receiver = threading.Thread(target=lambda: got.extend(p.receive(p.server)))
    receiver.start()  # arrival times stamped as they arrive
    for i in range(40):
        sent.append(time.monotonic())
        p.client.sendto(i.to_bytes(4, "big"), p.proxy.listen_address)
        time.sleep(0.005)
    receiver.join(10.0)
    assert sorted(c for c, _ in got) == list(range(40))
    delays = [t - sent[c] for c, t in got]
    assert min(delays) >= 0.05 and max(delays) < 0.05 + 0.02 + 0.03
    assert max(delays) - min(delays) > 0.01  # the jitter spreads them
    assert [c for c, _ in got] != list(range(40))  # 20 ms of jitter over 5 ms gaps reorders


def _forward_side(p: _Pair) -> tuple[str, int]:
    """The proxy's forward socket, as the server sees it (after one datagram through)."""
    p.client.sendto(b"\x00\x00\x00\x00", p.proxy.listen_address)
    p.server.settimeout(1.0)
    _, addr = p.server.recvfrom(100)
    return addr


def test_replies_go_back_to_the_client_with_their_own_impairment(pairs: list[_Pair]) -> None:
    p = _pair(pairs, back=Impairment(loss=0.5), seed=5)
    proxy_side = _forward_side(p)
    for i in range(N):
        p.server.sendto(i.to_bytes(4, "big"), proxy_side)
        if i % 50 == 49:
            time.sleep(0.001)
    got = p.receive(p.client)
    stats = p.proxy.stats()
    assert stats["out"]["dropped"] == 0 and stats["back"]["received"] == N
    assert len(got) == stats["back"]["sent"] and abs(len(got) - N / 2) < 4 * (N / 4) ** 0.5


def test_a_stranger_on_the_forward_socket_is_ignored(pairs: list[_Pair]) -> None:
    p = _pair(pairs)
    proxy_side = _forward_side(p)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
        stranger.sendto(b"\x00\x00\x00\x09", proxy_side)
        assert p.receive(p.client, quiet_s=0.2) == []
    assert p.proxy.stats()["back"]["received"] == 0


def test_close_is_prompt_and_frees_the_port() -> None:
    proxy = LinkProxy(("127.0.0.1", 0), ("127.0.0.1", 9), out=Impairment(delay_s=5.0)).start()
    addr = proxy.listen_address
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(b"late", addr)  # still queued when closed
    t0 = time.monotonic()
    proxy.close()
    assert time.monotonic() - t0 < 0.5
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(addr)


@pytest.mark.parametrize(("kw", "match"), [
    ({"loss": 1.5}, "probability"), ({"delay_s": -1.0}, ">= 0"), ({"jitter_s": float("nan")}, "finite"),
])
def test_bad_impairments_are_refused(kw: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Impairment(**kw)


def test_non_loopback_is_refused() -> None:
    with pytest.raises(ValueError, match="loopback"):
        LinkProxy(("0.0.0.0", 0), ("127.0.0.1", 9))


@pytest.mark.parametrize(("args", "match"), [
    (["--listen", "127.0.0.1:0"], "required"),
    (["--listen", "nohost", "--forward", "127.0.0.1:9"], "HOST:PORT"),
    (["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9", "--loss", "2"], "probability"),
    (["--listen", "127.0.0.1:0", "--forward", "10.1.2.3:9"], "loopback"),
    (["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9", "--duration", "0"], "--duration"),
])
def test_command_line_errors_are_one_line(args: list[str], match: str,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
    assert err.startswith("python -m tools.linkproxy: error:")


def test_command_runs_for_its_duration_and_prints_counters() -> None:
    proc = subprocess.run([sys.executable, "-m", "tools.linkproxy", "--listen", "127.0.0.1:0",
                           "--forward", "127.0.0.1:9", "--loss-out", "0.5", "--duration", "0.3"],
                          capture_output=True, text=True, timeout=30, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("out   received=0") and "back" in proc.stdout


def test_command_stops_on_sigterm_and_prints_counters() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "tools.linkproxy", "--listen", "127.0.0.1:0",
                             "--forward", "127.0.0.1:9"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    assert proc.stderr.readline().startswith("linkproxy: 127.0.0.1:")  # listening
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0 and out.startswith("out   received=0"), err
