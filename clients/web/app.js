// @ts-check
// The page: a live arcball over a preview of the scene, a recorder of drag paths, uploads of
// a person's own model, and a render panel that sends the recording to the service and shows
// the frames it makes. Each part lives in a module of its own; this one starts them.

import { updateRecordingControls } from "./controls.js";
import { installInput } from "./input.js";
import { installJobs } from "./jobs.js";
import { installRecording } from "./recording.js";
import { installScenes } from "./scenes.js";
import { installView } from "./view.js";

installView();
installInput();
installRecording();
installJobs();
updateRecordingControls();
installScenes();
