# orthowrist_ros: `make demo` runs the whole suite once, `make test` runs the test suite.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# DDS never leaves loopback; each run gets its own domain unless the caller chose one.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 77
export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)$(if $(AMENT_PREFIX_PATH),:$(AMENT_PREFIX_PATH))
export MPLBACKEND ?= Agg

.PHONY: all venv ros-tools demo test bench reference-bags clean

all: venv

venv: $(STAMP)

$(STAMP): requirements.txt constraints.txt setup.py setup.cfg
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -r requirements.txt -c constraints.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	# setup.cfg sends the entry scripts to lib/orthowrist_ros (ros2 run); link them into bin too.
	for f in $(VENV)/lib/orthowrist_ros/*; do ln -sf ../lib/orthowrist_ros/$${f##*/} $(VENV)/bin/; done
	touch $(STAMP)

# The ROS 2 tools no wheel provides (ros2cli, launch, launch_ros) and the message packages
# tf2_msgs (/tf, /tf_static) and control_msgs, from the sources in ../shared/vendor beside the
# repository (or ROS_TOOLS_VENDOR=DIR); test_ros_tools.py runs them and skips without them.
# Where a Jazzy install is sourced, its `ros2` is used. The stamp is named by a hash of the
# vendor folder's files (the installer among them): a changed folder is installed again, a
# fresh copy of the same one is not.
ROS_TOOLS_VENDOR ?= $(abspath $(CURDIR)/../shared/vendor)
ROS_TOOLS_INSTALLER := $(wildcard $(ROS_TOOLS_VENDOR)/install-ros-tools.sh)
ROS_TOOLS_HASH := $(if $(ROS_TOOLS_INSTALLER),$(shell cd "$(ROS_TOOLS_VENDOR)" && \
  find . -type f | LC_ALL=C sort | xargs sha256sum | sha256sum | cut -c1-16))
ROS_TOOLS_STAMP := $(VENV)/.ros-tools-$(ROS_TOOLS_HASH)

ros-tools: $(ROS_TOOLS_STAMP)

$(ROS_TOOLS_STAMP): | $(STAMP)
	@test -n "$(ROS_TOOLS_INSTALLER)" || \
	  { echo "ros-tools: no shared/vendor/install-ros-tools.sh beside the repository" \
	    "(set ROS_TOOLS_VENDOR=DIR)" >&2; exit 1; }
	rm -f $(VENV)/.ros-tools $(VENV)/.ros-tools-*
	$(ROS_TOOLS_INSTALLER) $(VENV)
	touch $(ROS_TOOLS_STAMP)

# The demo's bag has /tf when tf2_msgs is there: built once from ../shared/vendor when that is
# beside the repository; without it visualization_node says in one line that /tf is off.
demo: venv $(if $(ROS_TOOLS_INSTALLER),$(ROS_TOOLS_STAMP))
	$(VENV)/bin/wrist_bringup --ros-args --params-file config/wrist.yaml --params-file config/demo.yaml

test: venv
	$(PY) -m pytest -q

# bags/reference_*.mcap: the demo run and two variants (bags/README.md); their /tf and
# /tf_static need tf2_msgs, so ros-tools first.
reference-bags: ros-tools
	$(PY) bags/make_reference_bags.py

bench: venv
	$(VENV)/bin/orthowrist bench model --json

clean:
	rm -rf build install log
