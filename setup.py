"""Puts ``tui_irl_gymnasium.pth`` at the top of the wheel (next to the package in site-packages).

Everything else is in pyproject.toml. The ``.pth`` line registers ``tui_irl/Warehouse-v0`` with
Gymnasium whenever Gymnasium is imported (see ``tui_irl/gym_plugin.py``). Regular wheels get it
from ``build_py``; editable installs (``pip install -e``) from ``editable_wheel``, which writes
the files of an editable wheel's top folder itself.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.editable_wheel import editable_wheel

PTH = "tui_irl_gymnasium.pth"
SOURCE = str(Path(__file__).parent / PTH)


class BuildPyWithPth(build_py):
    """build_py that also copies the ``.pth`` file into the build's top folder."""

    def run(self):
        super().run()
        if not self.editable_mode:
            self.copy_file(SOURCE, str(Path(self.build_lib) / PTH))

    def get_outputs(self, include_bytecode=True):
        outputs = super().get_outputs(include_bytecode)
        return outputs if self.editable_mode else [*outputs, str(Path(self.build_lib) / PTH)]


class EditableWheelWithPth(editable_wheel):
    """editable_wheel that also puts the ``.pth`` file into the editable wheel."""

    def _run_build_commands(self, dist_name, unpacked_wheel, build_lib, tmp_dir):
        result = super()._run_build_commands(dist_name, unpacked_wheel, build_lib, tmp_dir)
        self.copy_file(SOURCE, str(Path(unpacked_wheel) / PTH))
        return result


setup(cmdclass={"build_py": BuildPyWithPth, "editable_wheel": EditableWheelWithPth})
