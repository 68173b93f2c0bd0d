"""dsdnet.Client against `dsdnet serve`: the same motions as Run.predict, concurrent
requests, refusals with the server's message, and a clean stop on SIGTERM."""

import signal
import subprocess
import threading

import numpy as np
import pytest

import dsdnet
from dsdnet.client import png_bytes


@pytest.fixture(scope="module")
def server(cli, run):
    proc = subprocess.Popen([cli, "serve", "--run", str(run.path), "--addr", "127.0.0.1:0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.startswith("listening on http://"), line + proc.stderr.read()
    url = line.split()[2]
    yield proc, url
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def test_the_client_gets_what_run_predict_gives(server, run, data):
    _, url = server
    client = dsdnet.Client(url)
    assert client.health() == {"status": "ok"}
    info = client.info()
    assert info["run"]["task"] == "cutting"
    assert tuple(info["run"]["image_shape"]) == run.image_shape
    image = data.images[0]
    local = run.predict(image)[0]
    for sent in (image, png_bytes(image)):
        answer = client.predict(sent)
        assert answer.count == local.count
        assert answer.joining == "offline"
        np.testing.assert_array_equal(answer.positions, local.positions)
        np.testing.assert_array_equal(np.array(answer.segments[0]["goal"]), local.goal[0])
    stop = client.predict(image, joining="stop", rate=200)
    assert stop.joining == "stop" and stop.dt == pytest.approx(1 / 200)
    assert stop.velocities.shape == stop.positions.shape
    same = client.predict_json(png_bytes(image), joining="stop", rate=200)
    np.testing.assert_array_equal(same.positions, stop.positions)
    bare = client.predict(image, motion=False)
    assert bare.positions is None
    # A controller that runs the executor itself: the same motion as the server's.
    ex = dsdnet.dmp.Executor(client.dmps(bare), joining="stop")
    rows = []
    while not ex.finished:
        rows.append(ex.step(1 / 200)[0])
    np.testing.assert_allclose(np.array(rows), stop.positions, atol=1e-12)


def test_concurrent_clients_share_batches(server, data):
    _, url = server
    client = dsdnet.Client(url)
    answers, errors = {}, []

    def one(i):
        try:
            answers[i] = client.predict(data.images[i % len(data.images)], motion=False)
        except Exception as e:  # noqa: BLE001
            errors.append(e)

    threads = [threading.Thread(target=one, args=(i,)) for i in range(24)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(answers) == 24
    assert client.info()["stats"]["errors"] == 0


def test_refusals_carry_the_servers_message(server, data):
    _, url = server
    client = dsdnet.Client(url)
    with pytest.raises(dsdnet.ServeError) as e:
        client.predict(np.zeros((8, 8), dtype=np.uint8))
    assert e.value.status == 422 and "the run reads 100x100" in e.value.message
    with pytest.raises(dsdnet.ServeError) as e:
        client.predict(data.images[0], joining="jump")
    assert e.value.status == 422 and "unknown joining 'jump'" in e.value.message
    with pytest.raises(dsdnet.ServeError) as e:
        client.predict(b"not an image")
    assert e.value.status == 415
    with pytest.raises(ValueError):
        dsdnet.Client("ftp://example")
    assert client.health()["status"] == "ok"


def test_sigterm_stops_the_server_cleanly(server):
    proc, _ = server
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "stopped:" in out
