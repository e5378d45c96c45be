"""``mgslam vocab train``: train a bag-of-words vocabulary on the ORB descriptors of image folders."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "vocab",
        help="place-recognition vocabulary (bag of ORB words): train one",
        description="Bag-of-words vocabularies for place recognition "
        "(hierarchical k-majority over ORB, tf-idf).",
    )
    sub = parser.add_subparsers(dest="vocab_command", metavar="ACTION")
    train = sub.add_parser(
        "train",
        help="train a vocabulary on the images of one or more folders",
        description="Extracts ORB descriptors as tracking does (the tracker's feature preset) from every "
        "image of each folder (a data set folder's rgb/), clusters them into a tree of BRANCHING^DEPTH "
        "words at most, weights the words by tf-idf and writes the vocabulary file atomically.",
    )
    train.add_argument("image_dirs", nargs="+", type=Path, metavar="IMAGE_DIR", help="folders of images")
    train.add_argument(
        "--out", type=Path, required=True, metavar="FILE", help="vocabulary file to write (.bin)"
    )
    train.add_argument(
        "--branching", type=int, default=10, metavar="K", help="children per node (default: 10)"
    )
    train.add_argument("--depth", type=int, default=4, metavar="L", help="levels of the tree (default: 4)")
    train.add_argument(
        "--iterations", type=int, default=10, help="k-majority iterations per node (default: 10)"
    )
    train.add_argument("--every", type=int, default=1, metavar="N", help="use every N-th image (default: 1)")
    train.add_argument(
        "--features",
        type=int,
        default=None,
        metavar="N",
        help="ORB keypoints per image (default: the tracker's)",
    )
    train.add_argument("--seed", type=int, default=0, help="seed of the k-means++ draws (default: 0)")
    train.set_defaults(handler=run_train)
    parser.set_defaults(handler=lambda args: parser.print_help() or 2)


def run_train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mgslam.config.tracking import TrackingConfig
    from mgslam.features.vocabulary_file import save_vocabulary
    from mgslam.features.vocabulary_training import (
        TrainingSettings,
        collect_training_images,
        image_descriptors,
        train_vocabulary,
    )

    settings = TrainingSettings(args.branching, args.depth, args.iterations, args.seed)
    orb = TrackingConfig().features.orb
    if args.features is not None:
        orb = dataclasses.replace(orb, n_features=args.features)
    paths = collect_training_images(args.image_dirs, args.every)
    start = time.perf_counter()
    with tqdm(total=len(paths), unit="image", desc="ORB", leave=False) as bar:
        descriptors = image_descriptors(paths, orb, progress=lambda done, _total: bar.update(done - bar.n))
    with tqdm(total=1, unit="descr", desc="tree", leave=False, unit_scale=True) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        vocabulary = train_vocabulary(descriptors, settings, progress=progress)
    size = save_vocabulary(vocabulary, args.out)
    n_desc = sum(len(d) for d in descriptors)
    seconds = time.perf_counter() - start
    print(
        f"wrote {args.out}: {vocabulary.n_words} words (k={settings.branching}, L={settings.depth}) from "
        f"{n_desc} descriptors of {len(paths)} images, {size / 1024:.0f} KiB, {seconds:.1f} s"
    )
    return 0
