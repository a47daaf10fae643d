"""Exceptions raised for bad user input."""


class ManipulatorFileError(ValueError):
    """A manipulator file is malformed or uses something this loader does not support.

    The message names the file and the element (or attribute) at fault.
    """

    def __init__(self, path, element: str, problem: str):
        self.path = str(path)
        self.element = element
        super().__init__(f"{self.path}: {element}: {problem}")


class OutputError(ValueError):
    """An output path breaks the output rules; the message names the path and the rule."""


class TrajectoryError(ValueError):
    """A trajectory file or array is malformed; the message names the file and field."""
