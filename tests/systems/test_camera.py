import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.sensors import ImageRgba8U

from kiel_drake.systems.camera import GreyCamera, rgba_to_grey


def _rgba(h=48, w=64):
    image = ImageRgba8U(w, h)
    data = np.zeros((h, w, 4), np.uint8)
    data[..., 0] = 200
    data[..., 1] = 100
    data[..., 2] = 50
    data[..., 3] = 255
    data[10:20, 30:40, :3] = 255
    image.mutable_data[:] = data
    return image


def _eval(camera, image):
    context = camera.CreateDefaultContext()
    camera.get_input_port().FixValue(context, AbstractValue.Make(image))
    return camera.get_output_port().Eval(context)


def test_grey_conversion_is_luma():
    out = _eval(GreyCamera(), _rgba())
    assert out.dtype == np.uint8 and out.shape == (48, 64)
    expected = round(0.299 * 200 + 0.587 * 100 + 0.114 * 50)
    assert abs(int(out[0, 0]) - expected) <= 1
    assert out[15, 35] == 255


def test_noise_is_seeded_and_has_requested_spread():
    a = _eval(GreyCamera(noise_std=5.0, seed=3), _rgba())
    b = _eval(GreyCamera(noise_std=5.0, seed=3), _rgba())
    assert np.array_equal(a, b)
    clean = _eval(GreyCamera(), _rgba())
    diff = a.astype(float) - clean
    assert 4.0 < diff[25:, :].std() < 6.0


def test_barrel_distortion_pulls_points_towards_centre():
    h = w = 101
    data = np.zeros((h, w, 4), np.uint8)
    data[..., 3] = 255
    data[:, 90, :3] = 255  # a vertical line near the right border
    image = ImageRgba8U(w, h)
    image.mutable_data[:] = data
    out = _eval(GreyCamera(width=w, height=h, focal=150.0, k1=-0.3), image)
    cols_centre = np.argmax(out[50])
    cols_corner = np.argmax(out[5])
    assert cols_centre < 90  # barrel: moved inwards
    assert cols_corner < cols_centre  # more so far from the centre


def test_bad_input_rejected():
    with pytest.raises(ValueError, match="RGBA"):
        rgba_to_grey(np.zeros((4, 4), np.uint8))
    with pytest.raises(ValueError, match="noise_std"):
        GreyCamera(noise_std=-1)
    with pytest.raises(ValueError, match="distortion needs"):
        GreyCamera(k1=-0.2)
