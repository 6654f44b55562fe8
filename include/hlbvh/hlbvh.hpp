// Umbrella header of the hlbvh library.
#pragma once

#include "hlbvh/build.hpp"
#include "hlbvh/bvh.hpp"
#include "hlbvh/errors.hpp"
#include "hlbvh/file.hpp"
#include "hlbvh/input.hpp"
#include "hlbvh/node.hpp"
#include "hlbvh/options.hpp"
#include "hlbvh/validate.hpp"
