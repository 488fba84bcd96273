from quad_sitl.vehicle.loader import Vehicle, load_vehicle, parse_vehicle

__all__ = ["Vehicle", "load_vehicle", "parse_vehicle"]
