"""Toy-world rendering speed against the JPEG encoding of the same images.

Peer: ``cv2.imencode('.jpg')`` of the rendered images, the I/O floor that
writing the dataset pays anyway. Goal: >= 200 rendered images/s.
"""
import argparse
import sys
import time

import cv2

from lowlight_mm.datasets.toy import render_image


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--num', type=int, default=1000)
    parser.add_argument('--quick', action='store_true', help='100 images')
    args = parser.parse_args(argv)
    n = 100 if args.quick else args.num
    t0 = time.perf_counter()
    imgs = [render_image(0, i).image for i in range(n)]
    ours = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    for im in imgs:
        cv2.imencode('.jpg', im, [cv2.IMWRITE_JPEG_QUALITY, 95])
    peer = n / (time.perf_counter() - t0)
    print(f'toy_render: ours {ours:.0f} img/s, peer (JPEG encode of the same images) '
          f'{peer:.0f} img/s, ratio {ours / peer:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
