import sys
from pathlib import Path

# robot_plans.py (hand-built plans) is shared with tests/pdl2.
sys.path.insert(0, str(Path(__file__).parent))
