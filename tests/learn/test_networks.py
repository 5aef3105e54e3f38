import pytest
import torch
from diffusers import DDIMScheduler
from torch import nn

from dexforce_core.learn import ConditionalUnet1D, CropAugment, ResNet18
from dexforce_core.learn.ddim import FusedDdim
from dexforce_core.learn.gemm_conv import GemmConv1d, GemmConvTranspose1d


@pytest.mark.parametrize(
    ("c_in", "c_out", "k", "stride", "pad"), [(7, 16, 5, 1, 2), (16, 16, 3, 2, 1), (16, 8, 1, 1, 0)]
)
@pytest.mark.parametrize("batch", [1, 3])
def test_gemm_conv1d_matches_pytorch_values_and_gradients(c_in, c_out, k, stride, pad, batch):
    torch.manual_seed(0)
    ours = GemmConv1d(c_in, c_out, k, stride, pad)
    ref = nn.Conv1d(c_in, c_out, k, stride, pad)
    ref.load_state_dict(ours.state_dict())
    x = torch.randn(batch, c_in, 16, requires_grad=True)
    x_ref = x.detach().clone().requires_grad_(True)
    y, y_ref = ours(x), ref(x_ref)
    torch.testing.assert_close(y, y_ref, atol=1e-5, rtol=1e-5)
    y.square().sum().backward()
    y_ref.square().sum().backward()
    torch.testing.assert_close(x.grad, x_ref.grad, atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(ours.weight.grad, ref.weight.grad, atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("batch", [1, 2])
def test_gemm_conv_transpose_matches_pytorch(batch):
    torch.manual_seed(0)
    ours = GemmConvTranspose1d(16, 8, 4, 2, 1)
    ref = nn.ConvTranspose1d(16, 8, 4, 2, 1)
    ref.load_state_dict(ours.state_dict())
    x = torch.randn(batch, 16, 8)
    torch.testing.assert_close(ours(x), ref(x), atol=1e-5, rtol=1e-5)
    assert ours(x).shape == (batch, 8, 16)


def test_unet_split_film_equals_joint_conditioning():
    torch.manual_seed(0)
    unet = ConditionalUnet1D(
        6, 10, down_dims=(16, 32, 64), kernel_size=5, n_groups=8, step_embed_dim=32
    )
    x, k, cond = torch.randn(3, 16, 6), torch.tensor([0, 40, 99]), torch.randn(3, 10)
    y = unet(x, k, cond)
    assert y.shape == (3, 16, 6)
    split = unet.denoise(x, unet.film_step(k) + unet.film_cond(cond))
    torch.testing.assert_close(split, y, atol=1e-5, rtol=1e-5)


def test_reference_sized_unet_has_the_reference_parameter_count():
    # DP's ConditionalUnet1D, down_dims 256/512/1024, 12-d actions, 2 x (512 + 24)-d obs.
    unet = ConditionalUnet1D(12, 2 * (512 + 24))
    assert sum(p.numel() for p in unet.parameters()) == 78_367_116


def test_fused_ddim_step_equals_diffusers_step():
    sched = DDIMScheduler(
        num_train_timesteps=100, beta_schedule="squaredcos_cap_v2", clip_sample=True
    )
    fused = FusedDdim(sched, 16)
    torch.manual_seed(0)
    x = torch.randn(2, 16, 5) * 3
    ref = x.clone()
    for i, t in enumerate(fused.timesteps):
        eps = torch.randn(2, 16, 5)
        ref = sched.step(eps, t, ref).prev_sample
        x = fused.step(i, x, eps)
        torch.testing.assert_close(x, ref, atol=1e-5, rtol=1e-5)


def test_resnet18_maps_images_to_512_features_with_group_norm():
    net = ResNet18()
    assert not any(isinstance(m, nn.BatchNorm2d) for m in net.modules())
    norms = [m for m in net.modules() if isinstance(m, nn.GroupNorm)]
    assert all(m.num_groups == m.num_channels // 16 for m in norms)
    assert net(torch.randn(2, 3, 48, 48)).shape == (2, 512)
    assert sum(p.numel() for p in net.parameters()) == 11_176_512  # torchvision's minus fc


def test_crop_is_random_in_training_and_central_in_eval():
    crop = CropAugment(10, 10, ratio=0.8)
    x = torch.arange(100.0).view(1, 1, 10, 10).repeat(64, 1, 1, 1)
    out = crop.train()(x)
    assert out.shape == (64, 1, 8, 8)
    corners = {int(v) for v in out[:, 0, 0, 0]}
    assert len(corners) > 1 and corners <= {0, 1, 2, 10, 11, 12, 20, 21, 22}
    torch.testing.assert_close(out[:, 0, 1:, 0] - out[:, 0, :-1, 0], torch.full((64, 7), 10.0))
    central = crop.eval()(x)
    assert central[0, 0, 0, 0] == 11 and central.shape == (64, 1, 8, 8)


@pytest.mark.parametrize("channels", [16, 128])  # oneDNN kernel / cached polyphase GEMM
def test_no_grad_paths_match_pytorch_and_follow_weight_updates(channels):
    torch.manual_seed(0)
    up = GemmConvTranspose1d(channels, channels, 4, 2, 1)
    conv = GemmConv1d(channels, 2 * channels, 5, padding=2)
    x = torch.randn(1, channels, 8)
    for _ in range(2):
        with torch.inference_mode():
            ref_up = nn.functional.conv_transpose1d(x, up.weight, up.bias, 2, 1)
            torch.testing.assert_close(up(x), ref_up, atol=1e-5, rtol=1e-5)
            ref = nn.functional.conv1d(x, conv.weight, conv.bias, padding=2)
            torch.testing.assert_close(conv(x), ref, atol=1e-5, rtol=1e-5)
        with torch.no_grad():  # an optimiser or EMA step changes the weights in place
            up.weight.mul_(-2.0)
            conv.weight.add_(1.0)


def test_stock_kernels_baseline_computes_the_same_unet():
    from dexforce_core.learn.gemm_conv import stock_kernels

    torch.manual_seed(0)
    unet = ConditionalUnet1D(
        6, 10, down_dims=(16, 256), kernel_size=5, n_groups=8, step_embed_dim=32
    )
    x, k, cond = torch.randn(2, 16, 6), torch.tensor([3, 77]), torch.randn(2, 10)
    for grad in (True, False):
        with torch.set_grad_enabled(grad):
            ours = unet(x, k, cond)
            with stock_kernels():
                stock = unet(x, k, cond)
        torch.testing.assert_close(ours, stock, atol=1e-5, rtol=1e-4)
