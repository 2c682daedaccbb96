"""Seed-batched networks: Keras initialisation, per-seed independence, routing, save/load."""

import math

import torch

from uavswarm.rl.nets import EgocentricView, SeedBatchedMLP, SwarmQNetwork, load_swarm, save_swarm


def test_keras_default_initialisation():
    net = SeedBatchedMLP([0, 1], [243, 1013, 4], "relu", "softmax")
    w = net.weights[0]
    limit = math.sqrt(6 / (243 + 1013))
    assert w.shape == (2, 243, 1013)
    assert w.abs().max() <= limit and w.abs().max() > 0.99 * limit
    # uniform on [-limit, limit]: variance limit^2 / 3
    assert abs(w.var().item() - limit**2 / 3) < 0.02 * limit**2
    assert all(torch.count_nonzero(b) == 0 for b in net.biases)


def test_a_seeds_weights_do_not_depend_on_the_batch():
    alone = SeedBatchedMLP([3], [20, 8, 4], nets_per_seed=2)
    batched = SeedBatchedMLP([0, 1, 2, 3, 4], [20, 8, 4], nets_per_seed=2)
    for a, b in zip(alone.parameters(), batched.parameters()):
        assert torch.equal(a[0:2], b[6:8])  # rows s * 2 + m
    assert not torch.equal(alone.weights[0][0], alone.weights[0][1])  # each UAV's network its own


def test_forward_applies_each_seeds_weights():
    net = SeedBatchedMLP([0, 1], [5, 7, 4], "relu", "linear")
    x = torch.randn(2, 3, 5)
    out = net(x)
    for s in range(2):
        want = torch.relu(x[s] @ net.weights[0][s] + net.biases[0][s]) @ net.weights[1][s] + net.biases[1][s]
        assert torch.allclose(out[s], want, atol=1e-6)


def test_softmax_output_sums_to_one():
    net = SeedBatchedMLP([0], [5, 7, 4], "relu", "softmax")
    out = net(torch.randn(1, 9, 5))
    assert torch.allclose(out.sum(-1), torch.ones(1, 9)) and (out > 0).all()


def test_reinitialise_changes_only_the_given_seeds():
    net = SeedBatchedMLP([0, 1, 2], [5, 7, 4])
    before = [p.detach().clone() for p in net.parameters()]
    with torch.no_grad():
        for p in net.parameters():
            p.add_(1.0)
    net.reinitialise(torch.tensor([False, True, False]))
    for p, b in zip(net.parameters(), before):
        assert torch.equal(p[0], b[0] + 1) and torch.equal(p[2], b[2] + 1)
        if p.dim() == 3 and p.shape[-2] > 1:
            assert not torch.equal(p[1], b[1])  # a fresh draw, not the old weights


def test_swarm_routes_each_uav_to_its_network():
    mlp = SeedBatchedMLP([0, 1], [6, 5, 4], nets_per_seed=3)
    local = SwarmQNetwork(mlp, 3)
    obs = torch.randn(2, 3, 1, 2, 3)
    out = local(obs)
    for s in range(2):
        for i in range(3):
            row = s * 3 + i
            h = torch.relu(obs[s, i].flatten() @ mlp.weights[0][row] + mlp.biases[0][row, 0])
            assert torch.allclose(out[s, i], h @ mlp.weights[1][row] + mlp.biases[1][row, 0], atol=1e-6)
    shared = SwarmQNetwork(SeedBatchedMLP([0], [6, 5, 4]), 3)
    same = torch.randn(1, 1, 1, 2, 3).expand(1, 3, 1, 2, 3)
    out = shared(same)
    assert torch.equal(out[:, 0], out[:, 1]) and torch.equal(out[:, 1], out[:, 2])


def test_several_environments_per_seed_route_to_their_seed():
    for nets in (1, 3):
        mlp = SeedBatchedMLP([0, 1], [6, 5, 4], nets_per_seed=nets)
        single = SwarmQNetwork(mlp, 3)
        multi = SwarmQNetwork(mlp, 3, envs_per_seed=4)
        obs = torch.randn(8, 3, 1, 2, 3)  # rows 0-3 seed 0, rows 4-7 seed 1
        out = multi(obs)
        for b in range(8):
            s = b // 4
            alone = single(torch.cat([obs[b : b + 1]] * 2))[s]  # the seed's own networks
            assert torch.allclose(out[b], alone, atol=1e-6)


def test_save_and_load_round_trip(tmp_path):
    qnet = SwarmQNetwork(SeedBatchedMLP([4, 7], [6, 5, 4], "tanh", "softmax", nets_per_seed=2), 2)
    save_swarm(qnet, tmp_path / "n.pt")
    loaded, meta = load_swarm(tmp_path / "n.pt")
    obs = torch.randn(2, 2, 1, 2, 3)
    assert torch.equal(loaded(obs), qnet(obs))
    assert meta["seeds"] == [4, 7] and meta["nets_per_seed"] == 2


def test_egocentric_view_centres_every_plane_on_the_observing_uav():
    H, W = 3, 4
    view = EgocentricView(H, W)
    obs = torch.rand(5, 4, H, W)
    cells = [(0, 0), (2, 3), (1, 2), (0, 3), (2, 0)]
    obs[:, 3] = 0.0
    for k, (r, c) in enumerate(cells):
        obs[k, 3, r, c] = 1.0
    out = view(obs).reshape(5, 3, 2 * H - 1, 2 * W - 1)
    for k, (r, c) in enumerate(cells):
        for i in range(2 * H - 1):
            for j in range(2 * W - 1):
                rr, cc = r + i - (H - 1), c + j - (W - 1)
                inside = 0 <= rr < H and 0 <= cc < W
                expected = obs[k, :3, rr, cc] if inside else torch.zeros(3)
                assert torch.equal(out[k, :, i, j], expected)
    assert view.out_features(4) == 3 * 5 * 7


def test_identity_tells_apart_uavs_on_the_same_cell():
    mlp = SeedBatchedMLP([0], [2 * 2 * 2 + 3, 5, 4])
    qnet = SwarmQNetwork(mlp, 3, identity=True)
    same = torch.rand(1, 1, 2, 2, 2).expand(1, 3, 2, 2, 2)
    out = qnet(same)
    assert not torch.allclose(out[0, 0], out[0, 1]) and not torch.allclose(out[0, 1], out[0, 2])
    features = qnet.features(same, torch.arange(3)[None])
    assert torch.equal(features[0, :, -3:], torch.eye(3))


def test_save_and_load_keep_the_view_and_identity(tmp_path):
    qnet = SwarmQNetwork(SeedBatchedMLP([0], [3 * 3 * 3 + 2, 5, 4]), 2, view=EgocentricView(2, 2), identity=True)
    save_swarm(qnet, tmp_path / "n.pt")
    loaded, _ = load_swarm(tmp_path / "n.pt")
    obs = torch.zeros(1, 2, 4, 2, 2)
    obs[0, 0, 3, 0, 1] = obs[0, 1, 3, 1, 1] = 1.0
    obs[:, :, :3] = torch.rand(1, 2, 3, 2, 2)
    assert torch.equal(loaded(obs), qnet(obs))
