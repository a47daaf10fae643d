"""The engine's errors, by kind. ``InputError`` and its kinds are what the user gave (a file, a field, an array,
a parameter); the ``pchands`` command prints those as one line with exit status 2. Any other exception is a
bug, printed with its traceback (exit status 1).

A message names what is at fault in the library's own words (a file and field, a parameter of the function
called); ``InputError.parameter`` lets the command say the flag instead (``--screen-worlds`` for
``screen_worlds``).
"""


class InputError(ValueError):
    """Something the user gave is wrong; the message names it and what was expected.

    With ``parameter`` (the name of the function parameter at fault) the message reads ``parameter: problem``.
    """

    def __init__(self, problem: str, parameter: str | None = None):
        self.problem = problem
        self.parameter = parameter
        super().__init__(f"{parameter}: {problem}" if parameter else problem)

    def worded(self, names: dict[str, str]) -> str:
        """The message with the parameter as ``names`` spells it (a command's flags), else as it is."""
        if self.parameter and self.parameter in names:
            return f"{names[self.parameter]}: {self.problem}"
        return str(self)


class FileFormatError(InputError):
    """A file (or an array in it) is malformed; the message names the file and the field."""


class ManipulatorFileError(FileFormatError):
    """A manipulator file is malformed or uses something this loader does not support.

    The message names the file and the element (or attribute) at fault.
    """

    def __init__(self, path, element: str, problem: str):
        self.path = str(path)
        self.element = element
        super().__init__(f"{self.path}: {element}: {problem}")


class TrajectoryError(FileFormatError):
    """A trajectory file or array is malformed; the message names the file and field."""


class OutputError(InputError):
    """An output path breaks the output rules; the message names the path and the rule."""


class DeviceError(InputError):
    """A device that does not exist here, or too little memory on it for what was asked."""


class _AskFor:
    """A refusal whose remedy is a switch the caller did not pass: the message ends ``pass <switch>=True to …``,
    and ``worded`` says the command's flag instead (``pass --overwrite to …``)."""

    switch: str

    def worded(self, names: dict[str, str]) -> str:
        text = str(self)
        return text.replace(f"pass {self.switch}=True", f"pass {names[self.switch]}") if self.switch in names else text


class OutputExistsError(_AskFor, OutputError, FileExistsError):
    """An output exists and replacing it was not asked for (``overwrite``); also a ``FileExistsError``."""

    switch = "overwrite"

    def __init__(self, path, problem: str = "exists", remedy: str = "replace it"):
        self.path, self._what, self._remedy = str(path), problem, remedy
        super().__init__(f"{self.path}: {problem}; pass overwrite=True to {remedy}")

    def __reduce__(self):  # pickles (worker processes) with its own arguments
        return type(self), (self.path, self._what, self._remedy)


class OutsideFolderError(_AskFor, ManipulatorFileError):
    """A model file names a file outside its folder, and reading outside was not asked for (``allow_outside``)."""

    switch = "allow_outside"

    def __init__(self, path, element: str, reference: str, folder):
        self._args = (path, element, reference, folder)
        super().__init__(path, element, f"'{reference}' points outside the model's folder {folder}; pass "
                                        "allow_outside=True to read it")

    def __reduce__(self):
        return type(self), self._args
