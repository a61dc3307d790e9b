"""Default initialisation configs shared by the FastPose modules."""
import copy

# torchvision's ResNet initialisation, used where no pretrained weights come.
_CONV_BN_INIT = [
    dict(type='Kaiming', layer=['Conv2d']),
    dict(type='Constant', val=1, layer=['_BatchNorm'])
]


def conv_bn_init_cfg():
    """A fresh copy of the Kaiming-conv / unit-BN init config."""
    return copy.deepcopy(_CONV_BN_INIT)
