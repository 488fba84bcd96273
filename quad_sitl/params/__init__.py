"""Parameter store, parameter files and the Copter 3.2 -> 4.x conversion."""

from quad_sitl.params.convert32 import THESIS_TABLE_3_2, convert_legacy
from quad_sitl.params.files import LoadResult, load_param_file, parse_param_file, save_param_file
from quad_sitl.params.store import ParamError, ParamStore, UnknownParamError

__all__ = [
    "ParamStore", "ParamError", "UnknownParamError", "parse_param_file", "load_param_file", "save_param_file",
    "LoadResult", "convert_legacy", "THESIS_TABLE_3_2",
]
