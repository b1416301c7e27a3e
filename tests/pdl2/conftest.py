import sys
from pathlib import Path

# Hand-built plans shared with the robot tests.
sys.path.insert(0, str(Path(__file__).parents[1] / "robot"))
