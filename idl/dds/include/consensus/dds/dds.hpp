#pragma once
// Umbrella header of the consensus DDS layer.
#include "consensus/dds/config.hpp"
#include "consensus/dds/domain.hpp"
#include "consensus/dds/entity.hpp"
#include "consensus/dds/error.hpp"
#include "consensus/dds/listener.hpp"
#include "consensus/dds/qos.hpp"
#include "consensus/dds/status.hpp"
#include "consensus/dds/topic.hpp"
#include "consensus/dds/trust.hpp"
#include "consensus/dds/waitset.hpp"
#include "consensus/dds/wire.hpp"
