"""Typed specifications: what an experiment's inputs are and what one run is. A RunSpec
travels to the process (local thread or Dask worker) that runs it, so it holds everything
the run needs and nothing from the client's file system except the inputs' paths."""
from dataclasses import dataclass, field


@dataclass(frozen=True)
class SynthSource:
    """A synthetic input: uwscenesrc rendered once into the chapter's codec (as `./uwar synth`
    writes it), then decoded by every run."""
    env: str
    frames: int                  # num-buffers: the frames every run must deliver
    fps: tuple                   # (num, den)
    path_duration: str
    properties: tuple = ()       # further (uwscenesrc property, value) pairs from the query
    width: int = 1920
    height: int = 1080
    suffix: str = "mp4"
    encode: str = ""             # encoder ! muxer, from uwbench.scenes.ENVS
    every_property: tuple = ()   # every uwscenesrc property after the settings, (name, value): the identity
    build: str = ""              # the build's digest: another uwscenesrc renders other frames
    live: bool = False           # encode=none: not rendered; uwscenesrc feeds every run, truth in the buffers

    def launch(self):
        """A live input's source part: uwscenesrc in raw video of the site's size and rate."""
        return (f"{self.element()} ! video/x-raw,format=I420,width={self.width},height={self.height},"
                f"framerate={self.fps[0]}/{self.fps[1]}")

    def element(self):
        """The uwscenesrc element with its settings, as gst-launch text (no truth/location)."""
        from uwbench.experiment import quote_props
        return (f"uwscenesrc environment={self.env} num-buffers={self.frames} path-duration={self.path_duration}"
                + quote_props(self.properties))


@dataclass
class Input:
    name: str
    source: str                  # as written in the experiment
    kind: str                    # "synth", "file" or "frames"
    launch: str = ""             # gst-launch source part for files and frames (ends in raw video)
    path: str = ""               # the file (or frame pattern) it reads
    truth: str | None = None     # truth JSONL for files and frames, when present
    synth: SynthSource | None = None
    expected_frames: int | None = None   # frames a complete run delivers (found by preflight for files)
    identity: dict = field(default_factory=dict)   # what makes its frames these frames

    @property
    def synthetic(self):
        return self.kind == "synth"


@dataclass
class Grid:
    name: str
    inputs: list
    enhancers: list
    detectors: list
    tables: list


@dataclass
class Experiment:
    path: str
    name: str
    match_distance: float
    chapter: bool = False        # show the chapter's published numbers beside ours
    inputs: dict = field(default_factory=dict)     # name -> Input
    enhancers: dict = field(default_factory=dict)  # name -> preset text
    detectors: dict = field(default_factory=dict)  # name -> element text (a detector, then uwar elements after it)
    grids: list = field(default_factory=list)
    digest: str = ""             # sha256 of the file's bytes


@dataclass
class RunSpec:
    key: str                     # digest of everything that determines the result
    input: str
    enhancer: str
    detector: str
    middle: str                  # "videoconvert ! uwX name=enh0 ... ! DET name=det": after the source
    match_distance: float
    chain: str = ""              # middle's part before the detector ("": split from middle)
    detect: str = ""             # middle's detector part, "DET name=det ..."
    shares_chain: bool = False   # the chain's frames do not depend on the detector: may feed several
    needs: tuple = ()            # element names
    source_launch: str = ""      # files and frames: the source part
    synth: SynthSource | None = None
    expected_frames: int | None = None
    frame_tolerance: int = 0     # files: container durations round; synthetic and frames: exact
    timing: bool = False         # a --timing run (alone on the machine)
    plugin_path: str = ""
    registry: str = ""
    timeout: float = 3600.0
    cache_dir: str | None = None  # render cache; None: the worker's own (UWBENCH_CACHE or ~/.cache/uwbench)
    env: dict = field(default_factory=dict)   # extra environment of gst-launch

    @property
    def label(self):
        return f"{self.input} / {self.enhancer} / {self.detector}"
