#pragma once
// Everything public in one include.
#include "mvmocap/confidence.hpp"
#include "mvmocap/error.hpp"
#include "mvmocap/fusion.hpp"
#include "mvmocap/geometry.hpp"
#include "mvmocap/profile.hpp"
#include "mvmocap/protocol.hpp"
#include "mvmocap/recording.hpp"
#include "mvmocap/rig.hpp"
#include "mvmocap/server.hpp"
#include "mvmocap/skeleton.hpp"
#include "mvmocap/version.hpp"
