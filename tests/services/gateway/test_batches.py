"""Batches over real HTTP without a worker (their jobs stay queued): validation of the manifest,
cancel, listing, tenancy."""


def test_manifests_are_validated_and_a_batch_is_canceled(gateway):
    with gateway.client() as client:
        assert client.post("/v1/batches", json={"items": []}).status_code == 422
        too_many = {"items": [{"sku": f"S{i}", "image_url": "https://cdn.example/x.jpg"} for i in range(1001)]}
        assert client.post("/v1/batches", json=too_many).status_code == 422
        assert client.post("/v1/batches", json={"items": [{"sku": "A"}]}).status_code == 422
        # No DNS here: every public name is unresolvable, so the items are refused one by one.
        batch = client.post(
            "/v1/batches", json={"items": [{"sku": "A", "image_url": "https://cdn.invalid/a.jpg"}]}
        ).json()
        assert batch["counts"] == {"rejected": 1} and batch["done"] is True
        assert client.post(f"/v1/batches/{batch['id']}/cancel").json()["counts"] == {"rejected": 1}
        assert client.get("/v1/batches/01ARZ3NDEKTSV4RRFFQ69G5FAV").status_code == 404
