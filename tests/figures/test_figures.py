"""caging-figures on a real run: every figure written and a real picture; bad input refused with a clear message.

    test_figures.py CAGING_FIGURES CAGING_SIM CONFIG WORK_DIR CAGING_EXPERIMENT
"""
import json
import os
import shutil
import subprocess
import sys
import unittest

import matplotlib.image
import numpy

FIGURES, SIM, CONFIG, WORK, EXPERIMENT_TOOL = sys.argv[1:6]
HERE = os.path.dirname(os.path.abspath(__file__))
EXPERIMENT = os.path.join(HERE, "sample_experiment.json")
RUN_FIGURES = ["fig10_formation.png", "fig11_grip.png", "fig12_manipulation.png", "fig13_waiting.png",
               "fig14_alpha_closeup.png", "fig15_alpha.png"]
EXPERIMENT_FIGURES = ["fig16_phase_variance.png", "fig17_dtmc_vs_fsm.png"]


def figures(*args):
    return subprocess.run([FIGURES, *args], capture_output=True, text=True)


class Figures(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.run_dir = os.path.join(WORK, "run")
        shutil.rmtree(WORK, ignore_errors=True)
        sim = subprocess.run([SIM, "--config", CONFIG, "--out", cls.run_dir, "--quiet"], capture_output=True,
                             text=True)
        assert sim.returncode == 0, sim.stderr

    def assertRealPicture(self, path):
        self.assertTrue(os.path.exists(path), path)
        self.assertGreater(os.path.getsize(path), 10000, path)
        pixels = matplotlib.image.imread(path)
        self.assertGreater(min(pixels.shape[:2]), 200, path)
        colours, counts = numpy.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0, return_counts=True)
        self.assertGreater(len(colours), 100, f"{path}: {len(colours)} distinct colours")
        # Not one colour with a speck: the most common colour (the background) leaves a good part of the picture.
        self.assertLess(counts.max() / counts.sum(), 0.97, path)

    def test_a_run_gives_the_figures_of_each_phase_and_of_alpha(self):
        out = os.path.join(WORK, "figures_run")
        r = figures(self.run_dir, "--out", out)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(sorted(os.listdir(out)), sorted(RUN_FIGURES))
        for name in RUN_FIGURES:
            self.assertRealPicture(os.path.join(out, name))

    def test_an_experiment_adds_phase_variance_and_agents(self):
        out = os.path.join(WORK, "figures_experiment")
        r = figures(self.run_dir, "--out", out, "--experiment", EXPERIMENT)
        self.assertEqual(r.returncode, 0, r.stderr)
        for name in RUN_FIGURES + EXPERIMENT_FIGURES:
            self.assertRealPicture(os.path.join(out, name))

    def test_without_a_recording_the_trajectories_lack_only_the_obstacles(self):
        bare = os.path.join(WORK, "bare")
        os.makedirs(bare, exist_ok=True)
        for name in ("steps.csv", "summary.json"):
            shutil.copy(os.path.join(self.run_dir, name), bare)
        r = figures(bare)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("without the obstacles", r.stderr)
        self.assertRealPicture(os.path.join(bare, "figures", "fig12_manipulation.png"))

    def test_a_directory_that_is_no_run_is_refused_naming_it(self):
        missing = os.path.join(WORK, "no_such_run")
        r = figures(missing)
        self.assertEqual(r.returncode, 2)
        self.assertIn(os.path.join(missing, "steps.csv"), r.stderr)

    def test_caging_experiments_own_output_gives_the_experiment_figures(self):
        results = os.path.join(WORK, "experiment")
        run = subprocess.run([EXPERIMENT_TOOL, "--config", CONFIG, "--out", results, "--seeds", "3", "--quiet",
                              "--faults", "none;drop:robot-0@14+10=0.5"], capture_output=True, text=True)
        self.assertEqual(run.returncode, 0, run.stderr)
        out = os.path.join(WORK, "figures_from_tool")
        r = figures(self.run_dir, "--out", out, "--experiment", os.path.join(results, "experiment.json"))
        self.assertEqual(r.returncode, 0, r.stderr)
        for name in EXPERIMENT_FIGURES:
            self.assertRealPicture(os.path.join(out, name))
        r = figures(self.run_dir, "--out", out, "--experiment", os.path.join(results, "experiment.json"),
                    "--failure-model", "stale:robot-9@1+1")
        self.assertEqual(r.returncode, 2)
        self.assertIn("no failure model 'stale:robot-9@1+1'", r.stderr)

    def test_a_bad_experiment_file_is_refused_naming_the_field(self):
        with open(EXPERIMENT) as f:
            experiment = json.load(f)
        del experiment["agents"]["fsm"]["success_rate"]
        bad = os.path.join(WORK, "bad_experiment.json")
        with open(bad, "w") as f:
            json.dump(experiment, f)
        r = figures(self.run_dir, "--out", os.path.join(WORK, "bad"), "--experiment", bad)
        self.assertEqual(r.returncode, 2)
        self.assertIn(f"{bad}: agents.fsm.success_rate", r.stderr)

        experiment["agents"]["fsm"]["success_rate"] = 0.5
        experiment["agents"]["fsm"]["phase_variance"].pop()
        with open(bad, "w") as f:
            json.dump(experiment, f)
        r = figures(self.run_dir, "--out", os.path.join(WORK, "bad"), "--experiment", bad)
        self.assertEqual(r.returncode, 2)
        self.assertIn("agents.fsm.phase_variance", r.stderr)

        with open(bad, "w") as f:
            f.write("{not json")
        r = figures(self.run_dir, "--experiment", bad)
        self.assertEqual(r.returncode, 2)
        self.assertIn(f"{bad}: not JSON", r.stderr)

    def test_help_documents_the_experiment_shape(self):
        r = figures("--help")
        self.assertEqual(r.returncode, 0)
        for key in ("phase_variance", "success_rate", "example_phase", "time_s"):
            self.assertIn(key, r.stdout)


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1])
