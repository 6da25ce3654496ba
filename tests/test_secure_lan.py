"""Secure LAN mode: `mdcpp certs`, mutual TLS and the kernel's access control.

On loopback only (``tls/127.0.0.1:<free port>``). A run with ``--tls`` gives the plain
in-process run's ``result.json``; a session without a certificate of the run's CA cannot join;
a session holding robot 2's certificate cannot publish as robot 1, nor read robot 1's steps or
inbox. Each refusal is shown to be the policy's doing: the same act succeeds without it.
Tests that refuse something wait for a later message on the same link (a link keeps order), or
for a bounded zenoh connect timeout, never for an amount of time.
"""

from __future__ import annotations

import json
import queue
import stat
import subprocess
import threading
from pathlib import Path
from typing import Any

import msgpack
import pytest
import zenoh
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.serialization import load_pem_private_key
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
from test_agent_processes import FIG3, Kernel, Lines, announced, cli, reference, run, stop_all

from mdcpp_sim.cli import main
from mdcpp_sim.comm.certs import make_certs, parse_hosts
from mdcpp_sim.comm.envelope import pack
from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.security import Role, exposed_endpoints
from mdcpp_sim.comm.zenoh_session import listen_endpoints, make_config, open_session
from mdcpp_sim.errors import InputError
from mdcpp_sim.scenario import ZenohConfig

SEED = ("--seed", "7")  # paper_fig3 seed 7 covers every cell at t = 2677.9 s
RUN = "secure-test"


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> Path:
    """One run CA's certificates for robots 1-4 (default hosts)."""
    d = tmp_path_factory.mktemp("certs")
    make_certs(d, [1, 2, 3, 4], parse_hosts("localhost,127.0.0.1"))
    return d


@pytest.fixture(scope="module")
def other_ca(tmp_path_factory) -> Path:
    """Certificates with the same names from another CA."""
    d = tmp_path_factory.mktemp("other")
    make_certs(d, [1, 2, 3, 4], parse_hosts("localhost,127.0.0.1"))
    return d


# --- mdcpp certs -----------------------------------------------------------------------------


def test_certs_names_hosts_and_key_permissions(tmp_path, capsys):
    d = tmp_path / "c"
    assert main(["certs", str(d), "--robots", "1,2,5-6", "--hosts", "kernel.lan,192.0.2.10"]) == 0
    assert "robot-5" in capsys.readouterr().out
    names = ["ca.pem"] + [f"{n}.{ext}" for n in ("kernel", "robot-1", "robot-2", "robot-5",
                                                  "robot-6") for ext in ("pem", "key")]
    assert sorted(p.name for p in d.iterdir()) == sorted(names)  # no CA key is kept
    assert stat.S_IMODE(d.stat().st_mode) == 0o700
    ca = x509.load_pem_x509_certificate((d / "ca.pem").read_bytes())
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for name in ("kernel", "robot-1", "robot-2", "robot-5", "robot-6"):
        cert = x509.load_pem_x509_certificate((d / f"{name}.pem").read_bytes())
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == name
        assert cert.issuer == ca.subject
        cert.verify_directly_issued_by(ca)  # raises if the CA did not sign it
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert san.get_values_for_type(x509.DNSName) == ["kernel.lan"]
        assert [str(ip) for ip in san.get_values_for_type(x509.IPAddress)] == ["192.0.2.10"]
        eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        serves = {ExtendedKeyUsageOID.SERVER_AUTH} if name == "kernel" else set()
        assert set(eku) == {ExtendedKeyUsageOID.CLIENT_AUTH} | serves
        assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
        key_file = d / f"{name}.key"
        assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
        key = load_pem_private_key(key_file.read_bytes(), None)
        assert isinstance(key, ec.EllipticCurvePrivateKey)
        assert key.public_key().public_numbers() == cert.public_key().public_numbers()


def test_certs_default_hosts_are_loopback(tmp_path):
    assert main(["certs", str(tmp_path / "c"), "--robots", "3"]) == 0
    for name in ("kernel", "robot-3"):
        cert = x509.load_pem_x509_certificate((tmp_path / "c" / f"{name}.pem").read_bytes())
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert san.get_values_for_type(x509.DNSName) == ["localhost"]
        assert [str(ip) for ip in san.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]


def test_certs_refuse_to_overwrite_unless_forced(tmp_path, capsys):
    d = tmp_path / "c"
    assert main(["certs", str(d), "--robots", "1,2"]) == 0
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    assert main(["certs", str(d), "--robots", "2,3"]) == 2
    err = capsys.readouterr().err
    assert "already holds ca.pem" in err and "robot-2.pem" in err and "--force" in err
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before  # robot-3 not written either
    (d / "robot-2.key").chmod(0o644)
    assert main(["certs", str(d), "--robots", "2,3", "--force"]) == 0
    after = {p.name: p.read_bytes() for p in d.iterdir()}
    assert after["ca.pem"] != before["ca.pem"] and after["robot-2.key"] != before["robot-2.key"]
    assert "robot-3.pem" in after
    assert stat.S_IMODE((d / "robot-2.key").stat().st_mode) == 0o600


@pytest.mark.parametrize(("args", "message"), [
    (["--robots", "1,x"], "--robots: '1,x'"),
    (["--robots", "1,,2"], "bad item ''"),
    (["--robots", "0"], "robot ids from 1"),
    (["--robots", "4-2"], "bad item '4-2'"),
    (["--robots", "1,2,1"], "robot 1 is named twice"),
    (["--robots", "1-3,2"], "robot 2 is named twice"),
    (["--robots", "1", "--hosts", "a b"], "'a b' is neither an IP address nor a host name"),
    (["--robots", "1", "--hosts", "localhost,"], "an empty host name"),
    (["--robots", "1", "--days", "0"], "--days 0"),
])
def test_certs_bad_input_is_exit_2(args, message, tmp_path, capsys):
    assert exit_status(["certs", str(tmp_path / "c"), *args]) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert not (tmp_path / "c").exists()


def exit_status(argv: list[str]) -> int:
    """``mdcpp ARGV``'s exit status, in this process (a usage error exits from the parser)."""
    try:
        return main(argv)
    except SystemExit as e:
        return int(e.code)


def test_certs_into_an_unwritable_folder_is_exit_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["certs", str(blocker / "c"), "--robots", "1"]) == 2
    assert "cannot create the certificate folder" in capsys.readouterr().err
    assert main(["certs", str(blocker), "--robots", "1"]) == 2
    assert "not a folder" in capsys.readouterr().err


# --- zenoh settings --------------------------------------------------------------------------


def test_tls_settings_refuse_plain_endpoints_and_missing_files(certs, tmp_path):
    with pytest.raises(InputError, match=r"comm.zenoh.listen \(--listen\) = 'tcp/127.0.0.1:0'"):
        make_config(ZenohConfig(listen=["tcp/127.0.0.1:0"], tls=str(certs)))
    with pytest.raises(InputError, match=r"connect \(--connect\) = 'tcp/127.0.0.1:1'"):
        make_config(ZenohConfig(connect=["tcp/127.0.0.1:1"], listen=[], tls=str(certs)))
    with pytest.raises(InputError, match="needs comm.zenoh.mode: peer"):
        make_config(ZenohConfig(mode="client", connect=["tls/127.0.0.1:1"], tls=str(certs)))
    with pytest.raises(InputError, match=r"robot-9.pem is missing; this folder must hold ca.pem"):
        make_config(ZenohConfig(listen=[], tls=str(certs)), Role.robot(9))
    with pytest.raises(InputError, match="ca.pem is missing"):
        make_config(ZenohConfig(tls=str(tmp_path)))


def test_validate_checks_a_scenarios_tls_folder(certs, tmp_path, capsys):
    assert main(["validate", FIG3, "--set", f"comm.zenoh.tls={tmp_path}"]) == 2
    assert f"--tls {tmp_path} (comm.zenoh.tls): ca.pem is missing" in capsys.readouterr().err
    assert main(["validate", FIG3, "--set", f"comm.zenoh.tls={certs}"]) == 0


def test_plain_listening_beyond_loopback_warns(capsys, tmp_path):
    assert exposed_endpoints(["tcp/127.0.0.1:7447", "tcp/[::1]:1", "tcp/localhost:2",
                              "tls/127.0.0.2:3"]) == []
    assert exposed_endpoints(["tcp/0.0.0.0:7447", "tcp/192.0.2.10:1", "udp/[::]:2",
                              "garbage"]) == ["tcp/0.0.0.0:7447", "tcp/192.0.2.10:1",
                                              "udp/[::]:2", "garbage"]
    # 192.0.2.1 (TEST-NET) is no address of this machine: the session cannot open, nothing is
    # sent, and the warning comes before
    base = ["run", FIG3, "--agents", "external", "--join-timeout", "1", "--no-figures"]
    assert main([*base, "--out", str(tmp_path / "a"), "--listen", "tcp/192.0.2.1:7447",
                 "--insecure"]) == 1
    err = capsys.readouterr().err
    assert "warning: listening on tcp/192.0.2.1:7447 without --tls" in err
    assert main([*base, "--out", str(tmp_path / "b"), "--listen", "tls/192.0.2.1:7447",
                 "--tls", str(tmp_path / "none")]) == 2
    assert "warning" not in capsys.readouterr().err


# --- the policy, between sessions of this process --------------------------------------------


class Kernelside:
    """A session as the kernel opens it (mutual TLS, access control for robots 1-4, unless
    ``acl`` is False), subscribed to what the kernel subscribes to."""

    def __init__(self, certs: Path, acl: bool = True) -> None:
        self.keys = KeySpace(RUN)
        role = Role.kernel(RUN, [1, 2, 3, 4]) if acl else Role("kernel")
        self.session = open_session(ZenohConfig(tls=str(certs)), role)
        self.endpoint = listen_endpoints(self.session)[0]
        self.got: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
        self.tokens: queue.SimpleQueue[tuple[str, bool]] = queue.SimpleQueue()

        def on(sample: zenoh.Sample) -> None:
            self.got.put((str(sample.key_expr), sample.payload.to_bytes()))

        def on_token(sample: zenoh.Sample) -> None:
            self.tokens.put((str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

        self._subs = [self.session.declare_subscriber(self.keys.radio_wildcard, on),
                      self.session.declare_subscriber(self.keys.host_up("*"), on),
                      self.session.liveliness().declare_subscriber(self.keys.alive("*"),
                                                                   on_token)]

    def close(self) -> None:
        self.session.close()


def robot_session(certs: Path, robot_id: int, endpoint: str, timeout_ms: int = 5000,
                  mode: str = "peer") -> zenoh.Session:
    """A session holding robot ``robot_id``'s certificate, dialling ``endpoint``, which must
    connect (a refused connection is an error, after at most ``timeout_ms``); in zenoh mode
    ``mode`` (``mdcpp agent`` is a peer; a hostile robot may choose client)."""
    conf = make_config(ZenohConfig(connect=[endpoint], listen=[], tls=str(certs)),
                       Role.robot(robot_id))
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("connect/exit_on_failure", "true")
    conf.insert_json5("connect/timeout_ms", str(timeout_ms))
    return zenoh.open(conf)


def received(q: queue.SimpleQueue, until: set[str]) -> list[str]:
    """The keys taken from ``q`` until every key of ``until`` has come (10 s at most each)."""
    keys: list[str] = []
    while not until <= set(keys):
        keys.append(q.get(timeout=10)[0])
    return keys


def tap(session: zenoh.Session, keys: list[str]) -> dict[str, zenoh.Subscriber]:
    """A subscriber with a FIFO channel for each key, declared in order. zenoh fills the
    channels in the order samples arrive on the link, so once a later sample is in its channel,
    an earlier one is in its own (no callback threads between them)."""
    return {key: session.declare_subscriber(key, zenoh.handlers.FifoChannel(64))
            for key in keys}


def next_sample(sub: zenoh.Subscriber) -> zenoh.Sample:
    """The next sample of ``sub`` (10 s at most)."""
    wake = threading.Event()
    for _ in range(2000):
        sample = sub.try_recv()
        if sample is not None:
            return sample
        wake.wait(0.005)
    raise AssertionError(f"nothing arrived on {sub.key_expr}")


def wait_peers(session: zenoh.Session, n: int) -> None:
    """Until ``session`` has ``n`` peers (a declaration made after this reaches them)."""
    done = threading.Event()
    for _ in range(500):
        if len(list(session.info.peers_zid())) >= n:
            return
        done.wait(0.01)
    raise AssertionError(f"fewer than {n} peers")


@pytest.mark.parametrize("acl", [True, False], ids=["policy", "no-policy"])
def test_robot_2_cannot_publish_as_robot_1(certs, acl):
    """Robot 2's certificate puts on robot 1's radio and up keys, then on its own two: with
    the policy only its own puts arrive, without it all four (the link keeps order, and so
    does each of the kernel's subscribers, one for radio keys and one for up keys)."""
    k = Kernelside(certs, acl)
    keys = k.keys
    try:
        with robot_session(certs, 2, k.endpoint) as r2:
            forged, own = [keys.radio(1, 2), keys.host_up(1)], [keys.radio(2, 1), keys.host_up(2)]
            for key in forged + own:
                _wait_matching(r2, key)  # the kernel's subscriptions are known to robot 2
            r2.put(keys.radio(1, 2), pack(1, 2, 10**6, 0.0, "forged", 0))
            r2.put(keys.host_up(1), msgpack.packb({"kind": "join", "token": "forged"}))
            r2.put(keys.radio(2, 1), pack(2, 1, 0, 0.0, "own", 0))
            r2.put(keys.host_up(2), msgpack.packb({"kind": "join", "token": "own"}))
            got = received(k.got, set(own))
        assert sorted(got) == sorted(own if acl else forged + own)
    finally:
        k.close()


def _wait_matching(session: zenoh.Session, key: str) -> None:
    """Until a subscriber of ``key`` is known to ``session``."""
    pub = session.declare_publisher(key)
    try:
        for _ in range(1000):
            if pub.matching_status.matching:
                return
            threading.Event().wait(0.01)
        raise AssertionError(f"no subscriber of {key} became known")
    finally:
        pub.undeclare()


@pytest.mark.parametrize(("mode", "acl"), [("peer", True), ("client", True), ("peer", False)])
def test_robot_2_cannot_read_robot_1s_steps_or_inbox(certs, mode, acl):
    """Robot 2's certificate subscribes to robot 1's down and inbox keys and its own down
    key; the kernel puts on robot 1's two, then on robot 2's: with the policy robot 2 gets only
    its own."""
    k = Kernelside(certs, acl)
    keys = k.keys
    try:
        with robot_session(certs, 2, k.endpoint, mode=mode) as r2:
            theirs, own = [keys.host_down(1), keys.inbox(1)], keys.host_down(2)
            taps = tap(r2, [*theirs, own])  # declared in this order on the one link
            _wait_matching(k.session, own)
            for key in [*theirs, own]:
                k.session.put(key, b"step")
            next_sample(taps[own])
            heard = [key for key in theirs if taps[key].try_recv() is not None]
        assert heard == ([] if acl else theirs)
    finally:
        k.close()


@pytest.mark.parametrize(("mode", "acl", "forwarded"), [
    ("peer", False, False), ("client", False, True), ("client", True, False)])
def test_robots_meet_only_through_the_kernels_policy(certs, mode, acl, forwarded):
    """Robot 2 subscribes to robot 1's radio key; robot 1 puts on it; once the kernel has it,
    the kernel puts on robot 2's down key. A peer (what ``mdcpp agent`` is) gets only that: a
    zenoh peer does not route between its peers. A session that connects in client mode is
    routed to by the kernel, so without the policy it hears robot 1; the policy stops it."""
    k = Kernelside(certs, acl)
    keys = k.keys
    try:
        with robot_session(certs, 1, k.endpoint) as r1, \
                robot_session(certs, 2, k.endpoint, mode=mode) as r2:
            taps = tap(r2, [keys.radio(1, 2), keys.host_down(2)])
            _wait_matching(k.session, keys.host_down(2))
            _wait_matching(r1, keys.radio(1, 2))
            r1.put(keys.radio(1, 2), pack(1, 2, 0, 0.0, "hello", 0))
            assert k.got.get(timeout=10)[0] == keys.radio(1, 2)
            k.session.put(keys.host_down(2), b"marker")
            next_sample(taps[keys.host_down(2)])
            heard = taps[keys.radio(1, 2)].try_recv() is not None
        assert heard == forwarded
    finally:
        k.close()


def test_robot_2_cannot_declare_robot_1s_token(certs):
    """Robot 2's certificate declares ``alive/1`` and then ``alive/2``: the kernel sees only
    the second; robot 1's certificate may declare ``alive/1``."""
    k = Kernelside(certs)
    keys = k.keys
    try:
        with robot_session(certs, 2, k.endpoint) as r2:
            t1 = r2.liveliness().declare_token(keys.alive(1, "a1"))
            t2 = r2.liveliness().declare_token(keys.alive(2, "a2"))
            assert received(k.tokens, {keys.alive(2, "a2")}) == [keys.alive(2, "a2")]
            with robot_session(certs, 1, k.endpoint) as r1:
                t3 = r1.liveliness().declare_token(keys.alive(1, "a3"))
                assert k.tokens.get(timeout=10) == (keys.alive(1, "a3"), True)
                t3.undeclare()
            t1.undeclare()
            t2.undeclare()
    finally:
        k.close()


@pytest.mark.slow  # three refused connections wait out zenoh's connect timeout (1 s each)
def test_only_a_certificate_of_the_run_ca_connects(certs, other_ca):
    """Robot 1's certificate connects; the same name from another CA, a session that trusts
    the CA but shows no certificate, and one without TLS settings are refused by the TLS
    handshake (zenoh: "Unable to connect")."""
    k = Kernelside(certs)
    try:
        with robot_session(certs, 1, k.endpoint) as ok:
            wait_peers(ok, 1)
        no_cert = zenoh.Config()
        no_cert.insert_json5("transport/link/tls", json.dumps(
            {"root_ca_certificate": str(certs / "ca.pem")}))
        bare = zenoh.Config()
        for conf in (no_cert, bare):
            for key, value in (("connect/endpoints", [k.endpoint]), ("listen/endpoints", []),
                               ("scouting/multicast/enabled", False),
                               ("connect/exit_on_failure", True), ("connect/timeout_ms", 1000)):
                conf.insert_json5(key, json.dumps(value))
        for label, opener in [("another CA", lambda: robot_session(other_ca, 1, k.endpoint, 1000)),
                              ("no certificate", lambda: zenoh.open(no_cert)),
                              ("no TLS settings", lambda: zenoh.open(bare))]:
            with pytest.raises(zenoh.ZError, match="Unable to connect"):
                opener().close()
            assert list(k.session.info.peers_zid()) == [], label
    finally:
        k.close()


@pytest.mark.slow  # the refused connection waits out zenoh's connect timeout (1 s)
def test_a_robots_certificate_cannot_pose_as_the_kernel(certs):
    """A session listening with robot 2's certificate (as if it had taken the kernel's
    address) is refused by robot 1's agent: only the kernel's certificate may serve; the
    kernel's is accepted (the control)."""
    for server, ok in (("robot-2", False), ("kernel", True)):
        with open_session(ZenohConfig(tls=str(certs)), Role(server)) as fake:
            endpoint = listen_endpoints(fake)[0]
            if ok:
                robot_session(certs, 1, endpoint, 1000).close()
            else:
                with pytest.raises(zenoh.ZError, match="Unable to connect"):
                    robot_session(certs, 1, endpoint, 1000).close()


# --- whole runs ------------------------------------------------------------------------------


def start_secure(out: Path, run_id: str, certs: Path | None, *extra: str) -> Kernel:
    """``mdcpp run --agents external`` on a free loopback port, with ``--tls certs`` (plain
    if None)."""
    listen = "tls/127.0.0.1:0" if certs else "tcp/127.0.0.1:0"
    tls = ("--tls", str(certs)) if certs else ("--insecure",)
    proc = subprocess.Popen(
        cli("run", FIG3, *SEED, "--agents", "external", "--listen", listen, *tls,
            "--run", run_id, "--out", str(out), "--no-figures", *extra),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    stderr = Lines(proc.stderr)
    return Kernel(proc, stderr, announced(stderr, run_id)[0])


def agents(endpoint: str, run_id: str, certs: Path | None, ids=(1, 2, 3, 4),
           *extra: str) -> list[subprocess.Popen]:
    tls = ("--tls", str(certs)) if certs else ("--insecure",)
    return [subprocess.Popen(cli("agent", "--scenario", FIG3, "--id", str(k), "--connect",
                                 endpoint, "--run", run_id, *tls, *extra),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for k in ids]


@pytest.fixture(scope="module")
def plain_result(tmp_path_factory) -> bytes:
    """The undisturbed in-process run's ``result.json``."""
    return reference(tmp_path_factory.mktemp("ref"), "ref", *SEED)


@pytest.mark.processes
@pytest.mark.slow
def test_a_tls_run_with_spawned_agents_gives_the_in_process_result(certs, plain_result, tmp_path):
    out = tmp_path / "sp"
    proc = run(["run", FIG3, *SEED, "--agents", "spawn", "--tls", str(certs), "--out", str(out),
                "--no-figures"])
    assert proc.returncode == 0, proc.stderr
    assert (out / "result.json").read_bytes() == plain_result
    timing = json.loads((out / "timing.json").read_text())
    assert timing["zenoh"]["tls"] == str(certs)


class Forger:
    """A zenoh session on the kernel's endpoint (with robot 2's certificate, or plain) that,
    at each step of robot 2 it sees, forges robot 1: a well-formed radio envelope on
    ``radio/1/2`` with a fresh seq and that step's time, and a report on ``kernel/host/1/up``;
    it counts what it receives of robot 1's ``down`` and ``inbox``."""

    def __init__(self, endpoint: str, run_id: str, certs: Path | None) -> None:
        self.keys = keys = KeySpace(run_id)
        cfg = ZenohConfig(connect=[endpoint], listen=[], tls=str(certs) if certs else None)
        self.session = open_session(cfg, Role.robot(2))
        self.robot2_steps = 0
        self.robot1_seen = 0
        self.forged = 0
        self._jobs: queue.SimpleQueue[float | None] = queue.SimpleQueue()

        def on_sample(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            if key in (keys.host_down(1), keys.inbox(1)):
                self.robot1_seen += 1
            elif key == keys.host_down(2):
                msg = msgpack.unpackb(sample.payload.to_bytes())
                if msg.get("kind") == "step":
                    self.robot2_steps += 1
                    self._jobs.put(msg["t"])

        self._subs = [self.session.declare_subscriber(k, on_sample) for k in
                      (keys.host_down(1), keys.inbox(1), keys.host_down(2))]
        self._thread = threading.Thread(target=self._forge, daemon=True)
        self._thread.start()

    def _forge(self) -> None:
        while (t := self._jobs.get()) is not None:
            self.session.put(self.keys.radio(1, 2),
                             pack(1, 2, 10**6 + self.forged, t, "forged", {"x": 1}))
            self.session.put(self.keys.host_up(1), msgpack.packb(
                {"kind": "report", "t": t, "nonce": 1, "report": msgpack.packb([[], 0, None,
                                                                               None])}))
            self.forged += 1

    def close(self) -> None:
        self._jobs.put(None)
        self._thread.join(10)
        self.session.close()


def forged_run(tmp_path: Path, name: str, certs: Path | None) -> tuple[dict[str, Any], Forger]:
    """An external run (TLS with ``certs``, else plain) while a :class:`Forger` forges."""
    run_id, out = f"{RUN}-{name}", tmp_path / name
    kernel = start_secure(out, run_id, certs)
    forger = Forger(kernel.endpoint, run_id, certs)
    team = agents(kernel.endpoint, run_id, certs)
    try:
        err = kernel.finish(timeout=120)
        assert kernel.proc.returncode in (0, 1), err
        assert all(a.wait(timeout=15) == 0 for a in team)
        got = json.loads((out / "result.json").read_text())
    finally:
        forger.close()
        stop_all([kernel.proc, *team])
    assert forger.robot2_steps > 0 and forger.forged > 0  # it was there and forged
    return got, forger


@pytest.mark.processes
@pytest.mark.slow
def test_with_tls_robot_2s_certificate_cannot_forge_or_read_robot_1(certs, plain_result,
                                                                     tmp_path):
    """The forged envelopes and reports are dropped by the kernel's access control before
    the kernel sees them: the result is byte for byte the undisturbed one (no ``malformed``,
    no ``rejected``), and the forger saw none of robot 1's steps or deliveries."""
    got, forger = forged_run(tmp_path, "tls", certs)
    assert got == json.loads(plain_result)
    assert (tmp_path / "tls" / "result.json").read_bytes() == plain_result
    assert forger.robot1_seen == 0


@pytest.mark.processes
@pytest.mark.slow
def test_without_tls_the_same_forgery_gets_through(plain_result, tmp_path):
    """The control: the same forger on a plain run reads robot 1's steps, its envelopes reach
    the router and its reports the kernel (the result records them)."""
    got, forger = forged_run(tmp_path, "plain", None)
    ref = json.loads(plain_result)
    assert forger.robot1_seen > 0
    assert got["kernel"]["rejected"]["unexpected"] > 0
    assert got["messages"] != ref["messages"]


@pytest.mark.processes
@pytest.mark.slow
def test_agents_without_a_certificate_of_the_run_ca_cannot_join(certs, other_ca, tmp_path):
    """Robot 1's agent shows a certificate of another CA, robot 2's none: neither joins; robot
    1 says why it may not have been answered, robot 2 (plain, dialling tls/) is told at once
    that it needs --tls, and the kernel names the robots that did not join (exit 1, nothing
    written)."""
    out = tmp_path / "run"
    kernel = start_secure(out, f"{RUN}-join", certs, "--join-timeout", "4")
    team = [*agents(kernel.endpoint, f"{RUN}-join", other_ca, (1,), "--join-timeout", "3"),
            *agents(kernel.endpoint, f"{RUN}-join", None, (2,), "--join-timeout", "3")]
    try:
        err = kernel.finish(timeout=60)
        outs = [a.communicate(timeout=30)[1] for a in team]
    finally:
        stop_all([kernel.proc, *team])
    assert kernel.proc.returncode == 1
    assert "agents for robots 1, 2, 3, 4 did not join within 4 s" in err
    assert [a.returncode for a in team] == [1, 2]
    assert "robot 1: no kernel answered within 3 s; over TLS only a kernel whose certificate " \
           f"is of the same run CA as {other_ca}" in outs[0]
    assert outs[1] == f"mdcpp agent: error: --connect {kernel.endpoint}: a tls/ endpoint is a " \
                      "kernel that speaks TLS; this agent is plain (--insecure): give --tls DIR " \
                      "(robot-2's certificate, from mdcpp certs)\n"
    assert not out.exists() or not (out / "result.json").exists()
