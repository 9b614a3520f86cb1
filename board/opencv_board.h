// The OpenCV side of the board: the predefined dictionary and the cv::aruco::CharucoBoard that matches a
// camrig CharucoBoard, for OpenCV 4.6 (contrib aruco) and 4.7+ (objdetect). Only this file and
// calib/charuco_detection.cpp know which OpenCV API is underneath.
#pragma once

#include <opencv2/core/version.hpp>
#include <string>

#if CV_VERSION_MAJOR > 4 || (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR >= 7)
#define CAMRIG_OPENCV_OBJDETECT_ARUCO 1
#include <opencv2/objdetect/aruco_board.hpp>
#include <opencv2/objdetect/aruco_dictionary.hpp>
#else
#define CAMRIG_OPENCV_OBJDETECT_ARUCO 0
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/aruco/dictionary.hpp>
#endif

#include "board/charuco_board.h"
#include "common/status.h"

namespace camrig {

// A predefined dictionary by name ("DICT_5X5_100"); unknown names are an error listing the valid ones.
Expected<cv::aruco::Dictionary> OpenCvDictionary(const std::string& name);

// The OpenCV board object with the same squares, markers, ids and corner ids as `board` (including the
// legacy even-row layout, which OpenCV 4.6/4.7 cannot create themselves).
Expected<cv::Ptr<cv::aruco::CharucoBoard>> MakeOpenCvBoard(const CharucoBoard& board);

}  // namespace camrig
