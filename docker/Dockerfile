# syntax=docker/dockerfile:1
# Vehicle computers (x86_64 and arm64): ROS 2 Jazzy from apt (the official image), the stack built
# with colcon; numpy, scipy, matplotlib and PyYAML from apt (apt's ROS message types are built
# against its numpy 1.26), the other Python dependencies from the repository's requirements.lock
# (without the PyPI ROS wheels and colcon, which apt provides: docker/filter_lock.py --apt-numeric).
#
#   docker build -f docker/Dockerfile -t auv-bbo:vehicle .          # context: the repository root
#   docker run --rm --network host --ipc host --pid host auv-bbo:vehicle launch vehicle
#   docker run --rm --network host --ipc host --pid host auv-bbo:vehicle route_planner
#   docker compose -f docker/compose.yaml up                          # the simulated graph
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PYTHONUNBUFFERED=1 \
    AUV_ROOT=/opt/auv

RUN apt-get update \
 && apt-get install -y --no-install-recommends python3-pip python3-venv python3-dev python3-colcon-common-extensions \
      python3-numpy python3-scipy python3-matplotlib python3-yaml \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/auv

# Python dependencies: the SAME lock minus ros-*/colcon-* and apt's numeric stack, in a venv that
# also sees apt's packages (rclpy, colcon, numpy come from apt; Ubuntu 24.04 forbids pip in the
# system Python).
COPY requirements.lock ./
COPY docker/filter_lock.py docker/
RUN python3 docker/filter_lock.py requirements.lock --apt-numeric -o /tmp/requirements.vehicle.txt \
 && python3 -m venv --system-site-packages /opt/auv/.venv \
 && /opt/auv/.venv/bin/pip install --no-cache-dir -r /tmp/requirements.vehicle.txt
ENV VIRTUAL_ENV=/opt/auv/.venv \
    PATH=/opt/auv/.venv/bin:$PATH

# colcon (from apt) runs under the venv interpreter, so the installed node scripts use it too.
COPY src/ src/
RUN source /opt/ros/jazzy/setup.bash \
 && mkdir -p ros2_ws && cd ros2_ws \
 && python "$(command -v colcon)" build --base-paths /opt/auv/src \
      --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE=/opt/auv/.venv/bin/python \
 && rm -rf build log

# Fail the image build, not the mission: message types with numpy arrays (apt nav_msgs and our
# interfaces) must convert under the numpy the venv sees (apt's).
RUN source /opt/ros/jazzy/setup.bash && source ros2_ws/install/setup.bash \
 && python -c "import numpy, scipy, filterpy, rclpy; \
from rclpy.serialization import serialize_message; \
from nav_msgs.msg import Odometry; from auv_interfaces.msg import SonarContacts; \
serialize_message(Odometry()); serialize_message(SonarContacts()); \
print('numpy', numpy.__version__, 'scipy', scipy.__version__)"

COPY docker/entrypoint.sh /usr/local/bin/auv-entrypoint
ENTRYPOINT ["/usr/local/bin/auv-entrypoint"]
CMD ["launch", "vehicle"]
