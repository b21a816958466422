"""relief-serve driven in a real headless browser (Debian's chromium and its driver).

Starts the real command on 127.0.0.1, uploads an example photo through the page, waits for
the result, checks that the 3D view is drawn and that the STL download is the mesh
relief-predict writes for the same photo, and saves a screenshot; then a corrupt upload:
its message appears on the page and the server keeps serving.
"""

import base64
import io
import json
import os
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
PHOTO = ROOT / "examples" / "photos" / "synthetic-seed114.png"
BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def server():
    from browser import start_server

    process, url = start_server()
    yield url, process
    process.terminate()
    process.wait(timeout=20)


@pytest.fixture(scope="module")
def browser():
    from browser import browser_available, headless_chromium

    if not browser_available():
        pytest.skip("needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)")
    driver = headless_chromium()
    yield driver
    driver.quit()


def _wait(browser, condition, seconds=120):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(browser, seconds, poll_frequency=0.3).until(lambda driver: condition(driver))


def test_a_photo_becomes_a_relief_in_3d(server, browser, tmp_path):
    from browser import open_page, upload_and_wait

    url, process = server
    open_page(browser, url)
    started = time.perf_counter()
    assert upload_and_wait(browser, PHOTO) == "done"
    seconds = time.perf_counter() - started
    assert int(browser.execute_script("return document.body.dataset.meshTriangles")) > 1000

    # The 3D view is drawn: the canvas holds the lit mesh, not one flat colour.
    def canvas(driver):
        data = driver.execute_script("return document.getElementById('viewer').toDataURL('image/png')")
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(data.split(",", 1)[1]))).convert("L"), np.float32)

    _wait(browser, lambda d: canvas(d).std() > 5, seconds=20)
    pixels = canvas(browser)
    assert pixels.std() > 5 and (pixels > 60).mean() > 0.02, (pixels.std(), (pixels > 60).mean())

    # The STL download is the mesh relief-predict writes for the same photo with its defaults.
    from selenium.webdriver.common.by import By

    link = browser.find_element(By.ID, "download-stl").get_attribute("href")
    served = urllib.request.urlopen(link).read()
    out = tmp_path / "cli"
    done = subprocess.run([str(BIN / "relief-predict"), str(PHOTO), "--out", str(out), "--formats", "stl", "--quiet"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    import trimesh

    ours, theirs = (
        trimesh.load(io.BytesIO(blob), file_type="stl") for blob in (served, (out / f"{PHOTO.stem}.stl").read_bytes())
    )
    assert np.array_equal(ours.faces, theirs.faces) and np.allclose(ours.vertices, theirs.vertices)

    screenshot = Path(os.environ.get("RELIEF_SERVE_SCREENSHOT", tmp_path / "serve.png"))
    browser.save_screenshot(str(screenshot))
    assert screenshot.stat().st_size > 10_000
    print(f"upload to 3D view: {seconds:.2f} s")


def test_style_and_settings_change_on_the_shown_photo_without_a_new_upload(server, browser):
    import zipfile

    from selenium.webdriver.common.by import By

    from browser import open_page, upload_and_wait

    url, _ = server
    open_page(browser, url)
    assert upload_and_wait(browser, PHOTO) == "done"
    queue = len(browser.find_elements(By.CSS_SELECTOR, "#queue li"))
    job_id = browser.execute_script("return document.body.dataset.shown")
    before = json.loads(urllib.request.urlopen(f"{url}/api/jobs/{job_id}").read())
    # A new style and a plaque setting, chosen in the form and applied to the shown photo.
    browser.execute_script("""
        for (const [id, value] of [["style", "l1"], ["shape", "oval"], ["frame_mm", "4"]]) {
          const control = document.getElementById(id);
          control.value = value;
          control.dispatchEvent(new Event("change", {bubbles: true}));
        }
        delete document.body.dataset.shown;""")
    browser.find_element(By.ID, "reexport").click()
    _wait(browser, lambda d: d.execute_script("return document.body.dataset.shown") == job_id)
    after = json.loads(urllib.request.urlopen(f"{url}/api/jobs/{job_id}").read())
    assert after["style"] == "l1" and after["options"]["shape"] == "oval" and after["options"]["frame_mm"] == 4
    assert after["report"]["seconds"]["network"] != before["report"]["seconds"]["network"]  # the new style ran
    assert len(browser.find_elements(By.CSS_SELECTOR, "#queue li")) == queue  # no new upload
    # The settings are in the page's address: opening it again fills the form with them.
    address = browser.current_url
    assert "style=l1" in address and "shape=oval" in address and "frame_mm=4" in address
    browser.get(address)
    _wait(browser, lambda d: d.execute_script("const s = document.getElementById('shape'); return s && s.value")
          == "oval")
    assert browser.execute_script("return document.getElementById('style').value") == "l1"
    # Every file in one zip, the meshes among them.
    with zipfile.ZipFile(io.BytesIO(urllib.request.urlopen(url + after["files"]["zip"]).read())) as package:
        names = set(package.namelist())
    stem = PHOTO.stem
    assert {f"{stem}.stl", f"{stem}.3mf", f"{stem}.obj", f"{stem}.glb", f"{stem}.json", f"{stem}.relief.exr",
            PHOTO.name} <= names


def test_a_relief_lower_than_asked_is_said_on_the_page(server, browser):
    from selenium.webdriver.common.by import By

    from browser import open_page, upload_and_wait

    url, _ = server
    open_page(browser, url)
    assert upload_and_wait(browser, PHOTO) == "done"
    assert browser.execute_script("return document.getElementById('message').textContent") == ""
    job_id = browser.execute_script("return document.body.dataset.shown")
    # A 20 mm plaque 5 mm deep: the figure is too narrow for that depth at the edge angle.
    browser.execute_script("""
        const control = document.getElementById("long_side_mm");
        control.value = "20";
        control.dispatchEvent(new Event("change", {bubbles: true}));
        delete document.body.dataset.shown;""")
    browser.find_element(By.ID, "reexport").click()
    _wait(browser, lambda d: d.execute_script("return document.body.dataset.shown") == job_id)
    report = json.loads(urllib.request.urlopen(f"{url}/api/jobs/{job_id}").read())["report"]
    message = browser.execute_script("return document.getElementById('message').textContent")
    assert report["export"]["relief_top_mm"] < 4.5
    assert message.startswith("warning: the relief stands") and "--size-mm" in message, message


def test_a_corrupt_upload_shows_its_message_and_the_server_goes_on(server, browser, tmp_path):
    url, process = server
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(PHOTO.read_bytes()[:300])
    from browser import open_page, upload_and_wait

    open_page(browser, url)
    assert upload_and_wait(browser, broken) == "failed"
    message = browser.execute_script("return document.getElementById('message').textContent")
    assert message.startswith("broken.jpg: ") and "check that the file is complete" in message, message
    assert process.poll() is None
    defaults = json.loads(urllib.request.urlopen(f"{url}/api/defaults").read())
    described = {setting["name"]: setting for setting in defaults["settings"]}
    assert described["mesh_method"]["default"] == "adaptive" and described["style"]["choices"] == ["l2", "l1", "normal"]
    assert "formats" not in described  # the server writes its own formats


def test_uploads_are_checked_before_they_are_kept(server):
    url, process = server
    boundary = "x1x"
    body = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"photo\"; filename=\"../../etc/x.gif\"\r\n"
            f"Content-Type: image/gif\r\n\r\nGIF89a\r\n--{boundary}--\r\n").encode()
    request = urllib.request.Request(f"{url}/api/jobs", data=body, method="POST",
                                     headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request)
    error = json.loads(refused.value.read())["error"]
    assert refused.value.code == 400 and error.startswith("x.gif: GIF files are not read"), error
    # A mask that is not a PNG is refused before the photo is kept.
    folders = list(Path(tempfile.gettempdir()).glob(f"relief-serve-{process.pid}-*"))
    before = set(folders[0].iterdir())
    body = b"".join([
        f"--{boundary}\r\nContent-Disposition: form-data; name=\"photo\"; filename=\"p.png\"\r\n\r\n".encode()
        + PHOTO.read_bytes() + b"\r\n",
        f"--{boundary}\r\nContent-Disposition: form-data; name=\"mask\"; filename=\"m.jpg\"\r\n\r\n".encode()
        + b"JFIF not a png\r\n", f"--{boundary}--\r\n".encode()])
    request = urllib.request.Request(f"{url}/api/jobs", data=body, method="POST",
                                     headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request)
    assert refused.value.code == 400 and "must be a PNG" in json.loads(refused.value.read())["error"]
    assert set(folders[0].iterdir()) == before


def _post_photo(url: str, path: Path, **fields) -> dict:
    boundary = "b0undary"
    parts = [
        f'--{boundary}\r\nContent-Disposition: form-data; name="{k}"\r\n\r\n{v}\r\n'.encode() for k, v in fields.items()
    ]
    parts.append((f"--{boundary}\r\nContent-Disposition: form-data; name=\"photo\"; filename=\"{path.name}\"\r\n"
                  "Content-Type: application/octet-stream\r\n\r\n").encode() + path.read_bytes() + b"\r\n")
    body = b"".join(parts) + f"--{boundary}--\r\n".encode()
    request = urllib.request.Request(f"{url}/api/jobs", data=body, method="POST",
                                     headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})
    return json.loads(urllib.request.urlopen(request).read())


def _until_done(url: str, job_id: str) -> dict:
    for _ in range(600):
        job = json.loads(urllib.request.urlopen(f"{url}/api/jobs/{job_id}").read())
        if job["status"] in ("done", "failed"):
            return job
        time.sleep(0.2)
    raise AssertionError(f"job {job_id} did not finish")


def test_photos_queue_and_mesh_settings_reexport_without_the_networks(server):
    import trimesh

    url, _ = server
    first = _post_photo(url, PHOTO)
    second = _post_photo(url, ROOT / "examples" / "photos" / "grace_hopper.jpg", style="l1")
    assert second["status"] == "queued" and second["queue_position"] >= 1  # waits for the first
    first, second = _until_done(url, first["id"]), _until_done(url, second["id"])
    assert first["status"] == second["status"] == "done" and second["style"] == "l1"
    network_seconds = first["report"]["seconds"]["network"]

    request = urllib.request.Request(f"{url}/api/jobs/{first['id']}/export", method="POST",
                                     data=json.dumps({"long_side_mm": 80, "relief_depth_mm": 2, "base_mm": 1}).encode(),
                                     headers={"Content-Type": "application/json"})
    assert json.loads(urllib.request.urlopen(request).read())["status"] == "queued"
    again = _until_done(url, first["id"])
    assert again["report"]["seconds"]["network"] == network_seconds  # the networks did not run again
    mesh = trimesh.load(io.BytesIO(urllib.request.urlopen(url + again["files"]["stl"]).read()), file_type="stl")
    extent = mesh.bounds[1] - mesh.bounds[0]
    assert abs(max(extent[:2]) - 80) < 1e-3 and abs(extent[2] - 3) < 0.02

    bad = urllib.request.Request(
        f"{url}/api/jobs/{first['id']}/export",
        method="POST",
        data=json.dumps({"relief_depth_mm": -1}).encode(),
        headers={"Content-Type": "application/json"},
    )
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(bad)
    assert refused.value.code == 400 and "Relief depth must be above 0" in json.loads(refused.value.read())["error"]


def test_an_uploaded_mask_is_used_as_the_photos_sidecar(server, tmp_path):
    url, _ = server
    rgb = np.asarray(Image.open(PHOTO))
    mask = np.zeros(rgb.shape[:2], np.uint8)
    mask[100:400, 200:420] = 255  # a box, nothing like the person
    mask_path = tmp_path / "box.png"
    Image.fromarray(mask).save(mask_path)
    boundary = "m4sk"
    body = b"".join([
        (f"--{boundary}\r\nContent-Disposition: form-data; name=\"photo\"; filename=\"{PHOTO.name}\"\r\n\r\n").encode()
        + PHOTO.read_bytes() + b"\r\n",
        (f"--{boundary}\r\nContent-Disposition: form-data; name=\"mask\"; filename=\"box.png\"\r\n\r\n").encode()
        + mask_path.read_bytes() + b"\r\n", f"--{boundary}--\r\n".encode()])
    request = urllib.request.Request(f"{url}/api/jobs", data=body, method="POST",
                                     headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})
    job = _until_done(url, json.loads(urllib.request.urlopen(request).read())["id"])
    assert job["status"] == "done" and job["report"]["mask_source"].startswith("sidecar:")
    used = np.asarray(Image.open(io.BytesIO(urllib.request.urlopen(url + job["files"]["mask"]).read()))) > 127
    assert np.array_equal(used, mask > 0)


def _request(url: str, path: str, *, data: bytes | None = None, headers: dict | None = None, method: str = "GET"):
    """(status, JSON body) of one request, errors included."""
    request = urllib.request.Request(url + path, data=data, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(request) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def test_a_rebinding_host_and_cross_site_requests_are_refused(server):
    url, _ = server
    status, body = _request(url, "/api/defaults", headers={"Host": "attacker.example:7860"})
    assert status == 421 and "attacker.example" in body["error"]
    for headers in ({"Origin": "http://attacker.example"}, {"Sec-Fetch-Site": "cross-site"}):
        status, body = _request(url, "/api/jobs", data=b"x", method="POST",
                                headers={"Content-Type": "multipart/form-data; boundary=b", **headers})
        assert status == 403 and "another web site" in body["error"]
    # The page's own requests pass: same origin, and the browser says so.
    host = url.split("//")[1]
    status, _ = _request(url, "/api/defaults", headers={"Origin": f"http://{host}", "Sec-Fetch-Site": "same-origin"})
    assert status == 200


def test_export_takes_json_only(server):
    url, _ = server
    job = _until_done(url, _post_photo(url, PHOTO)["id"])
    status, body = _request(url, f"/api/jobs/{job['id']}/export", data=b'{"base_mm": 2}', method="POST",
                            headers={"Content-Type": "text/plain"})
    assert status == 415 and "JSON" in body["error"]
    # Reports name files, never the server's folders.
    assert "/" not in job["report"]["photo"] and "/" not in job["report"]["mask_file"]
    assert "relief-serve-" not in json.dumps(job["report"])


def test_a_chunked_upload_over_the_limit_is_refused_while_it_streams():
    import http.client

    from browser import start_server

    process, url = start_server("--max-upload-mb", "1")
    try:
        host, port = url.split("//")[1].split(":")
        connection = http.client.HTTPConnection(host, int(port), timeout=60)
        connection.putrequest("POST", "/api/jobs")
        connection.putheader("Content-Type", "multipart/form-data; boundary=b0")
        connection.putheader("Transfer-Encoding", "chunked")  # no Content-Length to check
        connection.endheaders()
        head = b'--b0\r\nContent-Disposition: form-data; name="photo"; filename="big.png"\r\n\r\n'
        sent = 0
        try:
            for block in [head] + [b"\0" * 65536] * 48:  # 3 MB
                connection.send(f"{len(block):x}\r\n".encode() + block + b"\r\n")
                sent += len(block)
            connection.send(b"0\r\n\r\n")
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server stopped reading at the limit
        response = connection.getresponse()
        assert response.status == 413 and "limit of 1 MB" in json.loads(response.read())["error"]
        connection.close()
        folders = list(Path(tempfile.gettempdir()).glob(f"relief-serve-{process.pid}-*"))
        assert folders and not any(folders[0].iterdir())  # nothing of it was kept
    finally:
        process.terminate()
        process.wait(timeout=30)


def test_the_server_survives_a_job_that_kills_its_worker(server):
    import signal as signals

    from browser import children

    url, process = server
    job = _post_photo(url, PHOTO)
    workers = []
    for _ in range(600):  # the job is running once its worker process is there
        workers = [pid for pid in children(process.pid) if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()]
        if workers and _request(url, f"/api/jobs/{job['id']}")[1]["status"] == "running":
            break
        time.sleep(0.05)
    assert workers
    os.kill(workers[0], signals.SIGSEGV)  # what a native crash in a detector does
    crashed = _until_done(url, job["id"])
    assert crashed["status"] == "failed" and "worker stopped" in crashed["message"]
    assert "signal 11" in crashed["message"] and process.poll() is None
    again = _until_done(url, _post_photo(url, PHOTO)["id"])  # a new worker takes the next photo
    assert again["status"] == "done"


def test_sigterm_removes_the_temporary_folder_and_a_new_server_the_stale_ones(tmp_path):
    import signal as signals

    from browser import start_server

    stale = Path(tempfile.gettempdir()) / "relief-serve-999999999-stale"  # no such process
    stale.mkdir(exist_ok=True)
    (stale / "photo.png").write_bytes(b"left by a killed server")
    process, url = start_server()
    try:
        assert not stale.exists()
        job = _until_done(url, _post_photo(url, PHOTO)["id"])
        assert job["status"] == "done"
        folders = list(Path(tempfile.gettempdir()).glob(f"relief-serve-{process.pid}-*"))
        assert len(folders) == 1 and any(folders[0].iterdir())
    finally:
        process.send_signal(signals.SIGTERM)
        process.wait(timeout=30)
    assert not folders[0].exists()


def test_memory_stays_flat_over_30_jobs():
    from browser import memory_bytes, start_server

    process, url = start_server()
    try:
        sizes = []
        for number in range(30):
            assert _until_done(url, _post_photo(url, PHOTO)["id"])["status"] == "done"
            if number in (4, 29):
                sizes.append(memory_bytes(process.pid))
        assert sizes[1] <= 1.10 * sizes[0], f"{sizes[0] / 1e6:.0f} MB after 5 jobs, {sizes[1] / 1e6:.0f} MB after 30"
    finally:
        process.terminate()
        process.wait(timeout=30)


def test_the_composition_settings_reach_the_relief_and_a_change_predicts_again(server):
    url, _ = server
    job = _until_done(url, _post_photo(url, ROOT / "examples" / "photos" / "grace_hopper.jpg",
                                       frame_edges="keep", face_emphasis="0.5")["id"])
    assert job["status"] == "done", job
    assert job["composition"]["frame_edges"] == "keep" and job["report"]["composition"]["face_emphasis"] == 0.5
    request = urllib.request.Request(f"{url}/api/jobs/{job['id']}/export", method="POST",
                                     data=json.dumps({"frame_edges": "sink"}).encode(),
                                     headers={"Content-Type": "application/json"})
    urllib.request.urlopen(request).close()
    again = _until_done(url, job["id"])
    composition = again["report"]["composition"]
    assert composition["frame_edges"] == "sink" and composition["face_emphasis"] == 0.5  # the rest kept
    assert again["report"]["seconds"]["network"] != job["report"]["seconds"]["network"]  # predicted again
    bad = urllib.request.Request(f"{url}/api/jobs/{job['id']}/export", method="POST",
                                 data=json.dumps({"scale_percentile": 200}).encode(),
                                 headers={"Content-Type": "application/json"})
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(bad)
    assert refused.value.code == 400
    refused.value.close()  # its socket, unread


def test_the_file_chooser_offers_the_photo_types_the_reader_reads():
    import re

    from relief.photos import PHOTO_SUFFIXES

    page = (ROOT / "relief" / "serve" / "static" / "index.html").read_text()
    offered = re.search(r'id="file" type="file" accept="([^"]+)"', page).group(1).split(",")
    assert sorted(offered) == sorted(PHOTO_SUFFIXES)
