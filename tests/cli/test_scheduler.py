"""--scheduler: a hard deadline, one error line for anything that is not a working cluster."""

import socket
import struct
import threading

import pytest

from napari_curved_sections.cli import main


class _Server:
    """A local TCP service that accepts and then stays silent, or answers like HTTP."""

    def __init__(self, reply: bytes | None):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.reply, self.conns = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    @property
    def address(self):
        return f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            if self.reply is not None:
                conn.sendall(self.reply)

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize(
    "reply, expect",
    [
        (None, "no dask handshake within 1 s"),
        (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", "does not speak the dask"),
    ],
)
def test_scheduler_that_never_answers_or_speaks_http_exits_2_in_one_line(
    reply, expect, doc_path, npy_volume, tmp_path, capsys
):
    pytest.importorskip("distributed")
    server = _Server(reply)
    try:
        rc = main(["flatten", str(doc_path), str(npy_volume), "--out", str(tmp_path / "o"),
                   "--scheduler", server.address, "--connect-timeout", "1"])  # fmt: skip
    finally:
        server.close()
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith("error: cannot connect to the dask scheduler") and expect in err[0]


def test_scheduler_refusing_connections_exits_2(doc_path, npy_volume, tmp_path, capsys):
    pytest.importorskip("distributed")
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    rc = main(["flatten", str(doc_path), str(npy_volume), "--out", str(tmp_path / "o"),
               "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "1"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cannot connect" in err[0]


def test_a_service_speaking_msgpack_frames_but_not_dask_is_one_line(
    doc_path, npy_volume, tmp_path, capsys
):
    msgpack = pytest.importorskip("msgpack")
    pytest.importorskip("distributed")
    body = msgpack.dumps({"op": "nonsense", "x": 1})
    payload = struct.pack("<Q", 1) + struct.pack("<Q", len(body)) + body
    server = _Server(struct.pack("<Q", len(payload)) + payload)
    try:
        rc = main(["flatten", str(doc_path), str(npy_volume), "--out", str(tmp_path / "o"),
                   "--scheduler", server.address, "--connect-timeout", "5"])  # fmt: skip
    finally:
        server.close()
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "Traceback" not in err[0], err
    assert err[0].startswith("error: cannot connect to the dask scheduler")


def test_a_scheduler_without_workers_is_one_line_not_a_hang(
    doc_path, npy_volume, tmp_path, capsys
):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as c:
        rc = main(["flatten", str(doc_path), str(npy_volume), "--out", str(tmp_path / "o"),
                   "--scheduler", c.scheduler_address, "--connect-timeout", "2"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "has no workers" in err[0] and "dask worker" in err[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("value", ["1e300", "inf", "0", "-1", "nan"])
def test_connect_timeout_out_of_range_is_one_line(
    value, doc_path, npy_volume, tmp_path, cli_error
):
    line = cli_error(["flatten", doc_path, npy_volume, "--out", tmp_path / "o",
                      "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", value])  # fmt: skip
    assert "--connect-timeout" in line
