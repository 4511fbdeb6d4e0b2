"""Monte-Carlo campaigns: the same code path on a local process pool and on a Dask cluster."""

from concurrent.futures import ProcessPoolExecutor

from sitl.runners.campaign import campaign, summary


def test_small_campaign_on_a_local_pool(tmp_path):
    with ProcessPoolExecutor(2) as pool:
        rows = campaign("quick_line", 2, {"start", "wind"}, pool, tmp_path, seed=11, duration=25.0)
    assert len(rows) == 2 and all(r["completed"] for r in rows)
    assert rows[0]["start_east_m"] != rows[1]["start_east_m"]
    assert "runs 2" in summary(rows)
    assert {r["scenario"] for r in rows} == {"quick_line"}  # each run keeps the scenario's name


def test_small_campaign_on_a_local_dask_cluster(tmp_path):
    from dask.distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        rows = campaign("quick_line", 2, {"wind"}, client.get_executor(), tmp_path, seed=11, duration=25.0)
    assert len(rows) == 2 and all(r["completed"] for r in rows)
    assert rows[0]["wind_mps"] != rows[1]["wind_mps"]
