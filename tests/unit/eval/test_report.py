import base64
import io
import shutil
from html.parser import HTMLParser

import pytest
from PIL import Image
from tests.unit.eval.tiny_run import write_dataset, write_run

from mgslam.datasets import open_sequence
from mgslam.errors import EvaluationError
from mgslam.eval.image import ImageMetrics
from mgslam.eval.protocol import EVALUATION_PROTOCOL
from mgslam.eval.report import choose_views, write_report
from mgslam.eval.run_evaluation import evaluate_run
from mgslam.eval.run_results import ViewRecord

VOID = {"meta", "img", "br", "hr", "link", "input"}


class _Page(HTMLParser):
    """Checks that every non-void element is closed in order; collects images, text and tables."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.images: list[tuple[str, str]] = []
        self.text: list[str] = []
        self.tags: list[str] = []
        self.external: list[str] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.append(tag)
        if tag == "img":
            self.images.append((attrs.get("src", ""), attrs.get("alt", "")))
        if tag in ("link", "script") or (tag == "img" and not attrs.get("src", "").startswith("data:")):
            self.external.append(tag)
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1] if self.stack else 'nothing'}")
        else:
            self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def _parse(path) -> _Page:
    page = _Page()
    text = path.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    page.feed(text)
    page.close()
    assert page.errors == [] and page.stack == []
    return page


def _png(src: str) -> Image.Image:
    prefix = "data:image/png;base64,"
    assert src.startswith(prefix)
    image = Image.open(io.BytesIO(base64.b64decode(src[len(prefix) :], validate=True)))
    image.load()
    return image


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    sequence = open_sequence(write_dataset(root / "data"))
    run = write_run(root / "run", non_keyframe_offset_m=0.03)
    return run, sequence, evaluate_run(run, sequence)


@pytest.fixture(scope="module")
def report(evaluated):
    run, sequence, evaluation = evaluated
    return write_report(run, evaluation, sequence), evaluation


def test_report_is_valid_self_contained_html_with_its_images(report):
    path, _ = report
    assert path.name == "report.html"
    page = _parse(path)
    assert page.external == []
    alts = [alt for _, alt in page.images]
    assert alts == ["trajectory and ATE", "captured, rendered, depth and error", "PSNR per keyframe"]
    sizes = [_png(src).size for src, _ in page.images]
    assert all(w > 600 and h > 250 for w, h in sizes)
    # The view grid: 4 columns, one row per chosen view (worst, median, best, held-out).
    assert sizes[1][1] > 0.6 * sizes[1][0]
    assert "style" in page.tags and page.tags.count("table") >= 5


def test_report_states_the_protocol_summary_tables_and_timings(report):
    path, evaluation = report
    text = " ".join(_parse(path).text)
    assert " ".join(EVALUATION_PROTOCOL.split()) in " ".join(text.split())
    for needle in (
        "Headline",
        "ATE RMSE, all frames",
        "PSNR, training views",
        "The run",
        "Gaussians in map.ply",
        "475",
        "keyframes",
        "ATE, all frames [cm]",
        "ATE, keyframes [cm]",
        "training views",
        "non-keyframes",
        "every keyframe",
        "held-out views",
        "Timings per stage",
        "tracking: features",
        "tracking: pose",
        "950.0",
        "Run and tracking",
        "tracking 3.200 FPS",
        "Mapping",
        "time per keyframe 123.400 ms",
        "refine: iters 10",
        "tracking speed 3.2 FPS",
        "worst",
        "PSNR per keyframe",
    ):
        assert needle in text, needle
    ate_cm = evaluation.trajectory.ate.stats.rmse * 100
    assert f"{ate_cm:.3f}" in text
    assert f"{evaluation.rendering.groups['training_views'].psnr_db:.2f}" in text
    assert "PARTIAL" not in text and "run state complete" in text


def test_report_shows_the_viewer_screenshot_first_when_there_is_one(tmp_path, evaluated):
    run, sequence, evaluation = evaluated
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    picture = Image.new("RGB", (320, 200), (250, 120, 0))
    picture.save(copy / "viewer.png")
    page = _parse(write_report(copy, evaluation, sequence))
    assert page.images[0][1] == "the run in mgslam view"
    assert _png(page.images[0][0]).getpixel((5, 5)) == (250, 120, 0)
    text = " ".join(page.text)
    assert text.index("Headline") < text.index("The run in mgslam view") < text.index("Evaluation protocol")


def test_report_is_written_atomically_and_can_read_the_evaluation_from_metrics(evaluated, report):
    run, sequence, _ = evaluated
    path, _ = report
    first = _parse(path)
    assert write_report(run, None, sequence) == path
    assert len(_parse(path).images) == len(first.images)
    assert not [p.name for p in run.iterdir() if p.name.startswith(".") or p.suffix == ".tmp"]


def test_report_without_ground_truth_says_so(tmp_path, evaluated):
    run, sequence, _ = evaluated
    data = shutil.copytree(sequence.path, tmp_path / "data", ignore=shutil.ignore_patterns("heldout"))
    (data / "groundtruth.txt").unlink()
    bare = open_sequence(data)
    run_copy = shutil.copytree(run, tmp_path / "run")
    path = write_report(run_copy, evaluate_run(run_copy, bare), bare)
    page = _parse(path)
    assert [alt for _, alt in page.images] == ["captured, rendered, depth and error", "PSNR per keyframe"]
    text = " ".join(page.text)
    assert "no ground truth" in text and "no held-out views in the dataset" in text


def test_report_of_a_run_without_map_says_so(tmp_path, evaluated):
    run, sequence, _ = evaluated
    bare_run = shutil.copytree(run, tmp_path / "run")
    (bare_run / "map.ply").unlink()
    page = _parse(write_report(bare_run, evaluate_run(bare_run, sequence), sequence))
    assert [alt for _, alt in page.images] == ["trajectory and ATE"]
    assert "map.ply: not found" in " ".join(page.text)


def test_report_needs_an_evaluation(tmp_path, evaluated):
    run, sequence, _ = evaluated
    bare_run = shutil.copytree(run, tmp_path / "run")
    (bare_run / "metrics.json").write_text("{}")
    with pytest.raises(EvaluationError, match="no evaluation"):
        write_report(bare_run, None, sequence)


def test_choose_views_takes_worst_median_best_and_a_heldout_view():
    def record(i, psnr, kind="non_keyframe", sampled=True):
        return ViewRecord(i, 0.0, kind, sampled, ImageMetrics(psnr_db=float(psnr), ssim=1.0))

    records = [
        record(0, 30.0),
        record(5, "inf", "keyframe"),
        record(10, 20.0),
        record(7, 10.0, "keyframe", False),
        record(0, 25.0, "heldout", False),
        record(1, 27.0, "heldout", False),
    ]
    chosen = choose_views(records)
    assert [(r.kind, r.frame_index) for _, r in chosen] == [
        ("non_keyframe", 10),
        ("non_keyframe", 0),
        ("keyframe", 5),
        ("heldout", 1),
    ]
    assert chosen[0][0].startswith("worst: frame 10") and "PSNR inf dB" in chosen[2][0]
    assert len(choose_views([record(3, 12.0)])) == 1
