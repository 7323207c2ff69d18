"""/v1/jobs over HTTP."""

from __future__ import annotations

from jobs_fake_handlers import tiny_png


def test_unknown_job_is_a_404_that_says_which_id(client):
    response = client.get("/v1/jobs/nope")
    assert response.status_code == 404
    assert "nope" in response.json()["detail"]
    assert client.post("/v1/jobs/nope/cancel").status_code == 404
    assert client.get("/v1/jobs/nope/images/before").status_code == 404


def test_job_shows_status_progress_result_and_images(client, queue):
    job_id = queue.enqueue("sleep", {"seconds": 0})
    body = client.get(f"/v1/jobs/{job_id}").json()
    assert body["status"] == "queued" and body["attempts"] == 0 and body["result"] is None
    lease = queue.claim("w", lease_s=30)
    queue.heartbeat(lease, lease_s=30, progress={"done": 1, "total": 2})
    body = client.get(f"/v1/jobs/{job_id}").json()
    assert body["status"] == "running" and body["progress"] == {"done": 1, "total": 2}
    assert body["started_at"] is not None
    queue.complete(lease, {"success": True}, images={"after": tiny_png()})
    body = client.get(f"/v1/jobs/{job_id}").json()
    assert body["status"] == "succeeded" and body["result"] == {"success": True}
    assert body["attempts"] == 1 and body["finished_at"] is not None
    assert body["images"] == [{"name": "after", "url": f"/v1/jobs/{job_id}/images/after"}]
    image = client.get(body["images"][0]["url"])
    assert image.status_code == 200 and image.headers["content-type"] == "image/png"
    assert image.content == tiny_png()
    missing = client.get(f"/v1/jobs/{job_id}/images/before")
    assert missing.status_code == 404 and "after" in missing.json()["detail"]


def test_cancel_over_http(client, queue):
    queued = queue.enqueue("sleep", {})
    response = client.post(f"/v1/jobs/{queued}/cancel")
    assert response.status_code == 200 and response.json()["status"] == "cancelled"
    assert client.post(f"/v1/jobs/{queued}/cancel").status_code == 200  # idempotent
    running = queue.enqueue("sleep", {})
    queue.claim("w", lease_s=30)
    body = client.post(f"/v1/jobs/{running}/cancel").json()
    assert body["status"] == "running" and body["cancel_requested"] is True
    done = queue.enqueue("sleep", {})
    queue.complete(queue.claim("w", lease_s=30), {"ok": True})
    response = client.post(f"/v1/jobs/{done}/cancel")
    assert response.status_code == 409 and "succeeded" in response.json()["detail"]


def test_get_with_wait_returns_once_a_real_worker_finishes(client, queue, workers):
    workers.start()
    job_id = queue.enqueue("sleep", {"seconds": 0.5, "steps": 5})
    body = client.get(f"/v1/jobs/{job_id}", params={"wait_s": 30}).json()
    assert body["status"] == "succeeded" and body["progress"] == {"done": 5, "total": 5}
